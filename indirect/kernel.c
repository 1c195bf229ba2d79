/* tfcheck: the compiled Euler-solution integrator of the indirect engine.
 *
 * This file is not compiled on its own. indirect/kernel.py writes one translation unit per case:
 * a configuration block (TF_F_EXACT, TF_M_KIND, workspace sizes), the CasADi-generated C of the
 * shared model (ocp.model.euler_rhs_function / ocp.paper.paper_rhs_function, the variational
 * right-hand side ocp.model.variational_rhs_function, the wind jets and, for closed-form
 * surfaces, the surface jets), then this file. The model's mathematics is therefore never
 * re-typed here: this file only holds
 *   (a) a bicubic B-spline evaluator for spline surfaces: the B-spline is converted once to one
 *       bicubic polynomial per knot cell (Taylor coefficients about the cell's corner, from the
 *       B-spline basis and its derivatives); an evaluation is one interval search per axis and
 *       Horner's rule, giving the value and partials to third order in one pass,
 *   (b) the integrators: the fixed-step Kutta-Merson scheme and the adaptive Dormand-Prince
 *       5(4) pair, on the state (x, y, chi, J) and optionally its derivative by chi(0),
 *   (c) event location (closest approach, leaving the terrain, time limit): a cubic Hermite
 *       dense output gives the first guess, then the root is refined on true steps of the
 *       scheme from the start of the step (Illinois regula falsi).
 * No global state but (d): every call gets its model and options as arguments, and every work
 * array lives on the stack, so headings can run on several threads (tf_run_threads);
 *   (d) the interrupt guard (tf_guard): while the main thread of Python is in a call, SIGINT and
 *       SIGTERM also set the call's stop flag, which every trajectory checks each step.
 * The configuration block defines _POSIX_C_SOURCE (sigaction) before any header.
 * Layout of the jet vector (28 entries, ocp.model.JET3_NAMES):
 *   F Fx Fy Fxx Fxy Fyy Fxxx Fxxy Fxyy Fyyy | M Mx My Mxx Mxy Myy | u ux uy uxx uxy uyy | v ...
 */
#include <float.h>
#include <math.h>
#include <pthread.h>
#include <signal.h>
#include <string.h>

#ifndef TF_F_EXACT
#error "kernel.c must be included after the generated configuration block"
#endif
#ifndef TF_LEGENDRE
#define TF_LEGENDRE 0  /* 1: the running cost depends on chi, and tfg_hcc gives H_chichi (Eq. 30) */
#endif
#ifndef TF_BAND
#define TF_BAND 0      /* 1: the exterior penalty's band |gamma| < max: tfg_band gives sin(gamma) and its
                        * gradient, tfg_rhs_in/pos/neg (and tfg_var_*) the right-hand side of each piece */
#endif

#define TF_NJET3 28
#define TF_NJET 15
#define TF_NY_MAX 8      /* (x, y, chi, J) and their derivatives by chi(0) */
#define TF_NEVENT 5      /* closest approach, x < xmin, x > xmax, y < ymin, y > ymax */
/* Event root refinement stops when the bracket is this many ulps of the time wide. */
#define TF_EVENT_ULPS 4.0
#define TF_EVENT_MAXIT 60  /* regula-falsi iterations per event (Illinois: converges in ~5) */
#define TF_HERMITE_IT 40   /* Illinois iterations on the Hermite interpolant (first guess) */
#define TF_HERMITE_STOL 1e-12 /* ... stopped at this width in the step fraction (a guess only) */
/* The adaptive step has underflowed when it is below this many ulps of the time. */
#define TF_UNDERFLOW_ULPS 10.0
#define TF_ERR_NONFINITE 1e10 /* error norm given to a step whose estimate is not finite (reject) */
/* A step ended at a knot line may overshoot it by this fraction of the step: the kink then lies
 * within 1e-9 h of the step's start, and its error contribution (~ jump * (1e-9 h)^2) is far
 * below rounding. */
#define TF_KNOT_TOL 1e-9
/* An adaptive step's cell is the one holding y + TF_CELL_NUDGE h f: the path's own cell when y lies
 * on a knot line (a cut step ends within TF_KNOT_TOL h past it), and no other while the step
 * length h |f| exceeds the cell width by less than 1e6 (lattice cells: 0.01-0.03 of the extent). */
#define TF_CELL_NUDGE 1e-6
#define TF_KNOT_NEWTON_IT 6  /* Newton steps for a knot crossing (2 suffice from the Hermite guess) */
/* The adaptive controller (Hairer, Norsett & Wanner, Solving ODEs I, Sec. II.4). */
#define TF_SAFETY 0.9
#define TF_FAC_MIN 0.2
#define TF_FAC_MAX 10.0

enum { TF_CLOSEST = 0, TF_LEFT = 1, TF_TIME = 2, TF_FAILED = 3, TF_BUFFER_FULL = 4 };
enum { TF_OK = 0, TF_NONFINITE = 1, TF_UNDERFLOW = 2, TF_MAXSTEPS = 3, TF_STOPPED = 4, TF_LEGENDRE_FAILS = 5 };
enum { TF_KUTTA_MERSON = 0, TF_DOPRI5 = 1 };

typedef struct {
    const double *tx, *ty, *c; /* knots and coefficients c[i * (nty - 4) + j] (scipy tck order) */
    long ntx, nty;
    double *pp;     /* per cell, the 16 Taylor coefficients about its lower corner (tf_spline_prepare) */
    double gx, gy;  /* cells per unit length along x and y (first guess of the interval search) */
} tf_spline;

typedef struct {
    tf_spline F, M;
    double K, V;
    double goal[2];
    double xmin, xmax, ymin, ymax;
} tf_model;

typedef struct {
    int scheme, variational;
    int stop_after;  /* terminate at this closest approach (1: the first; 0: never) */
    int max_approaches;
    double dt;      /* Kutta-Merson step; for the adaptive scheme the first trial step */
    double t_max, rtol, atol;
    long max_steps;
    /* set to nonzero by another thread to stop the call: each trajectory checks it every step
     * and ends as failed (TF_STOPPED), the trajectories not yet begun are not begun (the Python
     * wrapper runs the call where an interrupt can reach it and sets this flag) */
    volatile int *stop;
} tf_options;

/* ------------------------------------------------------------------ (a) bicubic B-splines */
static long tf_interval(const double *t, long nt, double x)
{
    /* l with t[l] <= x < t[l+1], l in [3, nt-5] (clamped: the end intervals extend outward) */
    long lo = 3, hi = nt - 4;
    if (x >= t[hi - 1]) return hi - 1;
    if (x < t[lo + 1]) return lo;
    while (hi - lo > 1) {
        long mid = (lo + hi) / 2;
        if (x >= t[mid]) lo = mid; else hi = mid;
    }
    return lo;
}

/* The same interval, starting from the guess of a near-uniform knot vector (g cells per unit
 * length) and walking to the right cell: the same answer as tf_interval, in O(1) on lattices. */
static long tf_interval_guess(const double *t, long nt, double g, double x)
{
    long last = nt - 5;
    if (!(x >= t[4])) return 3;      /* also NaN */
    if (x >= t[last]) return last;
    double q = 3.0 + (x - t[3]) * g;
    long l = q < 3.0 ? 3 : (q > (double)last ? last : (long)q);
    while (l < last && x >= t[l + 1]) l++;
    while (l > 3 && x < t[l]) l--;
    return l;
}

/* ders[k][j]: k-th derivative (k = 0..3) of the cubic B-spline N_{l-3+j}(u), j = 0..3
 * (Piegl & Tiller, The NURBS Book, Algorithm A2.3, with p = n = 3). */
static void tf_basis(const double *U, long l, double u, double ders[4][4])
{
    double ndu[4][4], left[4], right[4], a[2][4];
    ndu[0][0] = 1.0;
    for (int j = 1; j <= 3; j++) {
        left[j] = u - U[l + 1 - j];
        right[j] = U[l + j] - u;
        double saved = 0.0;
        for (int r = 0; r < j; r++) {
            ndu[j][r] = right[r + 1] + left[j - r];
            double temp = ndu[r][j - 1] / ndu[j][r];
            ndu[r][j] = saved + right[r + 1] * temp;
            saved = left[j - r] * temp;
        }
        ndu[j][j] = saved;
    }
    for (int j = 0; j <= 3; j++) ders[0][j] = ndu[j][3];
    for (int r = 0; r <= 3; r++) {
        int s1 = 0, s2 = 1;
        a[0][0] = 1.0;
        for (int k = 1; k <= 3; k++) {
            double d = 0.0;
            int rk = r - k, pk = 3 - k;
            if (r >= k) {
                a[s2][0] = a[s1][0] / ndu[pk + 1][rk];
                d = a[s2][0] * ndu[rk][pk];
            }
            int j1 = (rk >= -1) ? 1 : -rk;
            int j2 = (r - 1 <= pk) ? k - 1 : 3 - r;
            for (int j = j1; j <= j2; j++) {
                a[s2][j] = (a[s1][j] - a[s1][j - 1]) / ndu[pk + 1][rk + j];
                d += a[s2][j] * ndu[rk + j][pk];
            }
            if (r <= pk) {
                a[s2][k] = -a[s1][k - 1] / ndu[pk + 1][r];
                d += a[s2][k] * ndu[r][pk];
            }
            ders[k][r] = d;
            int tmp = s1; s1 = s2; s2 = tmp;
        }
    }
    double fac = 3.0;
    for (int k = 1; k <= 3; k++) {
        for (int j = 0; j <= 3; j++) ders[k][j] *= fac;
        fac *= (3 - k);
    }
}

/* Converts the B-spline to one bicubic polynomial per cell: pp[16 * cell + 4 a + b] is the
 * coefficient of (x - tx[l])^a (y - ty[m])^b, i.e. the partial D^(a,b) S at the cell's lower
 * corner over a! b!, from the cell's own basis functions (Algorithm A2.3 above). Cells are the
 * knot intervals l = 3 .. ntx-5 (x) by m = 3 .. nty-5 (y), row-major. */
void tf_spline_prepare(tf_spline *s)
{
    static const double fact[4] = {1.0, 1.0, 2.0, 6.0};
    long ny = s->nty - 4, ncy = s->nty - 7;
    for (long l = 3; l <= s->ntx - 5; l++)
        for (long m = 3; m <= s->nty - 5; m++) {
            double bx[4][4], by[4][4], T[4][4];
            tf_basis(s->tx, l, s->tx[l], bx);
            tf_basis(s->ty, m, s->ty[m], by);
            const double *c0 = s->c + (l - 3) * ny + (m - 3);
            for (int a = 0; a < 4; a++)
                for (int j = 0; j < 4; j++) {
                    double acc = 0.0;
                    for (int i = 0; i < 4; i++) acc += c0[i * ny + j] * bx[a][i];
                    T[a][j] = acc;
                }
            double *pp = s->pp + 16 * ((l - 3) * ncy + (m - 3));
            for (int a = 0; a < 4; a++)
                for (int b = 0; b < 4; b++) {
                    double d = 0.0;
                    for (int j = 0; j < 4; j++) d += T[a][j] * by[b][j];
                    pp[4 * a + b] = d / (fact[a] * fact[b]);
                }
        }
}

/* When set, every spline is evaluated on the polynomial of the cell holding this point rather than
 * of the cell holding (x, y): one adaptive step, cut at the knot line it reaches, lies in one cell
 * and takes all its stages from that cell's polynomial. The third partials jump at knot lines, and
 * so does the variational equations' matrix A: a stage of a cut step evaluated just past the line,
 * in the next cell, would put an error of order h (A+ - A-) dz into dz/dchi0 at every crossing
 * (on two-hills 2.6e-5 relative at t = 0.9, not falling with the tolerance). Per thread, as the
 * kernel's batches run on several. */
static _Thread_local const double *tf_cell_of = NULL;

/* Value and partials of a bicubic spline at (x, y): out = S Sx Sy Sxx Sxy Syy for order 2,
 * followed by Sxxx Sxxy Sxyy Syyy for order 3. One interval search per axis, then Horner on the
 * cell's polynomial (tf_spline_prepare). */
static void tf_spline_jet(const tf_spline *s, double x, double y, int order, double *out)
{
    double cx = tf_cell_of ? tf_cell_of[0] : x, cy = tf_cell_of ? tf_cell_of[1] : y;
    long lx = tf_interval_guess(s->tx, s->ntx, s->gx, cx), ly = tf_interval_guess(s->ty, s->nty, s->gy, cy);
    const double *a = s->pp + 16 * ((lx - 3) * (s->nty - 7) + (ly - 3));
    double u = x - s->tx[lx], v = y - s->ty[ly];
    double P0[4], P1[4], P2[4], P3[4]; /* for each power of u: the polynomial in v and its v-derivatives */
    for (int i = 0; i < 4; i++) {
        const double *c = a + 4 * i;
        P0[i] = ((c[3] * v + c[2]) * v + c[1]) * v + c[0];
        P1[i] = (3.0 * c[3] * v + 2.0 * c[2]) * v + c[1];
        P2[i] = 6.0 * c[3] * v + 2.0 * c[2];
        P3[i] = 6.0 * c[3];
    }
#define TF_H0(P) (((P[3] * u + P[2]) * u + P[1]) * u + P[0])
#define TF_H1(P) ((3.0 * P[3] * u + 2.0 * P[2]) * u + P[1])
#define TF_H2(P) (6.0 * P[3] * u + 2.0 * P[2])
#define TF_H3(P) (6.0 * P[3])
    out[0] = TF_H0(P0);
    out[1] = TF_H1(P0);
    out[2] = TF_H0(P1);
    out[3] = TF_H2(P0);
    out[4] = TF_H1(P1);
    out[5] = TF_H0(P2);
    if (order >= 3) {
        out[6] = TF_H3(P0);
        out[7] = TF_H2(P1);
        out[8] = TF_H1(P2);
        out[9] = TF_H0(P3);
    }
#undef TF_H0
#undef TF_H1
#undef TF_H2
#undef TF_H3
}

/* ------------------------------------------------------------------ fields and right-hand side */
typedef int (*tf_generated)(const casadi_real **, casadi_real **, casadi_int *, casadi_real *, int);
static void tf_call2(tf_generated fn, double x, double y, double *out, double *w)
{
    const casadi_real *arg[2] = {&x, &y};
    casadi_real *res[1] = {out};
    fn(arg, res, 0, w, 0);
}

/* The JET3 vector of the case's fields at (x, y); order 2 leaves F's third partials at 0. */
static void tf_fields(const tf_model *m, double x, double y, int order, double *j)
{
    double w[TFG_SZ_W];
    (void)m; /* unused when every field is a closed form */
#if TF_F_EXACT
    (void)order;
    tf_call2(tfg_Fjet, x, y, j, w);
#else
    tf_spline_jet(&m->F, x, y, order, j);
    if (order < 3) j[6] = j[7] = j[8] = j[9] = 0.0;
#endif
#if TF_M_KIND == 0
    memcpy(j + 10, j, 6 * sizeof(double));
#elif TF_M_KIND == 1
    tf_spline_jet(&m->M, x, y, 2, j + 10);
#else
    tf_call2(tfg_Mjet, x, y, j + 10, w);
#endif
    tf_call2(tfg_wind, x, y, j + 16, w);
}

/* The 15-entry jet of ocp.model.JET_NAMES from the 28-entry JET3 vector. */
static void tf_jet15(const double *j3, double *j)
{
    memcpy(j, j3, 6 * sizeof(double));        /* F .. Fyy */
    memcpy(j + 6, j3 + 10, 3 * sizeof(double));  /* M Mx My */
    memcpy(j + 9, j3 + 16, 3 * sizeof(double));  /* u ux uy */
    memcpy(j + 12, j3 + 22, 3 * sizeof(double)); /* v vx vy */
}

/* y = (x, y, chi, J[, dx, dy, dchi, dJ]/dchi0); f = dy/dt. vm = var | (mode << 1): with var, the
 * variational equations d/dt (dz/dchi0) = A (dx, dy, dchi)/dchi0, A = d(rhs)/d(x, y, chi) from the
 * generated code; mode (TF_BAND) the exterior penalty's piece (0: the max itself). */
/* A generated function of (state, jet of order 2, K, V) at the state y, its outputs into res:
 * the right-hand side, H_chichi (tfg_hcc), sin(gamma) (tfg_band). */
static void tf_call_on_jet(const tf_model *m, tf_generated fn, const double *y, casadi_real **res)
{
    double j3[TF_NJET3], j15[TF_NJET], w[TFG_SZ_W];
    const casadi_real *arg[4] = {y, j15, &m->K, &m->V};
    tf_fields(m, y[0], y[1], 2, j3);
    tf_jet15(j3, j15);
    fn(arg, res, 0, w, 0);
}

static void tf_f(const tf_model *m, int vm, const double *y, double *f)
{
    casadi_real *res[2] = {f, NULL};
    int var = vm & 1;
    tf_generated rhs = tfg_rhs, vrhs = tfg_var;
#if TF_BAND
    switch (vm >> 1) {
    case 1: rhs = tfg_rhs_in; vrhs = tfg_var_in; break;
    case 2: rhs = tfg_rhs_pos; vrhs = tfg_var_pos; break;
    case 3: rhs = tfg_rhs_neg; vrhs = tfg_var_neg; break;
    default: break;
    }
#endif
    if (!var) {
        tf_call_on_jet(m, rhs, y, res);
    } else {
        double j3[TF_NJET3], w[TFG_SZ_W], A[12]; /* A column-major 4 x 3 */
        const casadi_real *arg[4] = {y, j3, &m->K, &m->V};
        tf_fields(m, y[0], y[1], 3, j3);
        res[1] = A;
        vrhs(arg, res, 0, w, 0);
        for (int r = 0; r < 4; r++) f[4 + r] = A[r] * y[4] + A[r + 4] * y[5] + A[r + 8] * y[6];
    }
}

/* ------------------------------------------------------------------ (b) one step of each scheme */
/* Merson's 5-stage method (Kutta-Merson); k1 = f(y) is given. 4 new evaluations. */
static void tf_km_step(const tf_model *m, int var, int n, const double *y, const double *k1,
                       double h, double *yn)
{
    double k2[TF_NY_MAX], k3[TF_NY_MAX], k4[TF_NY_MAX], k5[TF_NY_MAX], z[TF_NY_MAX] = {0};
    for (int i = 0; i < n; i++) z[i] = y[i] + h * k1[i] / 3.0;
    tf_f(m, var, z, k2);
    for (int i = 0; i < n; i++) z[i] = y[i] + h * (k1[i] + k2[i]) / 6.0;
    tf_f(m, var, z, k3);
    for (int i = 0; i < n; i++) z[i] = y[i] + h * (k1[i] + 3.0 * k3[i]) / 8.0;
    tf_f(m, var, z, k4);
    for (int i = 0; i < n; i++) z[i] = y[i] + h * (0.5 * k1[i] - 1.5 * k3[i] + 2.0 * k4[i]);
    tf_f(m, var, z, k5);
    for (int i = 0; i < n; i++) yn[i] = y[i] + h * (k1[i] + 4.0 * k4[i] + k5[i]) / 6.0;
}

/* Dormand & Prince 5(4) (Hairer, Norsett & Wanner, Table II.5.2); k1 given; 5 new evaluations
 * (the seventh stage is f(yn), evaluated by the caller). err gets h * (b - bhat) . k without k7
 * when k7 == NULL, else the full estimate. */
static const double DP_A[6][6] = {
    {1.0 / 5},
    {3.0 / 40, 9.0 / 40},
    {44.0 / 45, -56.0 / 15, 32.0 / 9},
    {19372.0 / 6561, -25360.0 / 2187, 64448.0 / 6561, -212.0 / 729},
    {9017.0 / 3168, -355.0 / 33, 46732.0 / 5247, 49.0 / 176, -5103.0 / 18656},
    {35.0 / 384, 0.0, 500.0 / 1113, 125.0 / 192, -2187.0 / 6784, 11.0 / 84}};
static const double DP_E[7] = {71.0 / 57600, 0.0, -71.0 / 16695, 71.0 / 1920, -17253.0 / 339200,
                               22.0 / 525, -1.0 / 40};

static void tf_dp_step(const tf_model *m, int var, int n, const double *y, const double *k1,
                       double h, double *yn, double K[6][TF_NY_MAX])
{
    double z[TF_NY_MAX];
    memcpy(K[0], k1, n * sizeof(double));
    for (int s = 1; s < 6; s++) {
        for (int i = 0; i < n; i++) {
            double acc = 0.0;
            for (int r = 0; r < s; r++) acc += DP_A[s - 1][r] * K[r][i];
            z[i] = y[i] + h * acc;
        }
        tf_f(m, var, z, K[s]);
    }
    for (int i = 0; i < n; i++) {
        double acc = 0.0;
        for (int r = 0; r < 6; r++) acc += DP_A[5][r] * K[r][i];
        yn[i] = y[i] + h * acc;
    }
}

typedef struct {
    const tf_model *m;
    const tf_options *o;
    int n, var;
    long nfev;
    int knot_axis;    /* knot-line event (TF_KNOT): 0 for x, 1 for y */
    double knot, knot_dir; /* the knot line's coordinate and the direction of travel (+-1) */
    int mode;         /* the exterior penalty's piece (TF_BAND): 0 the max (fixed step), 1 inside the
                       * band |gamma| < max, 2 beyond +max, 3 below -max (adaptive, mode by mode) */
} tf_ctx;
#define TF_VM(c) ((c)->var | ((c)->mode << 1)) /* tf_f's vm for the context */

/* One step of size h from (y, k1) with the chosen scheme, no error control. */
static void tf_step(tf_ctx *c, const double *y, const double *k1, double h, double *yn)
{
    if (c->o->scheme == TF_KUTTA_MERSON) {
        tf_km_step(c->m, TF_VM(c), c->n, y, k1, h, yn);
        c->nfev += 4;
    } else {
        double K[6][TF_NY_MAX];
        tf_dp_step(c->m, TF_VM(c), c->n, y, k1, h, yn, K);
        c->nfev += 5;
    }
}

/* ------------------------------------------------------------------ (c) events */
/* Event functions, each rising through zero at its event:
 * 0: g = (r - goal) . r_dot (closest approach); 1..4: leaving x >= xmin, x <= xmax, y >= ymin,
 * y <= ymax; TF_KNOT: crossing the knot line of the context (adaptive scheme on splines). */
#define TF_KNOT 5
#define TF_BAND_EDGE 6
#if TF_BAND
/* sin(gamma) at y (and its gradient in (x, y, chi) into grad, unless NULL), from tfg_band. */
static double tf_band(const tf_model *m, const double *y, double *grad)
{
    double s, ds[3];
    casadi_real *res[2] = {&s, ds};
    tf_call_on_jet(m, tfg_band, y, res);
    if (grad) memcpy(grad, ds, sizeof ds);
    return s;
}

/* The band event of the context's piece: >= 0 once the state has left it (inside the band:
 * sin^2 gamma >= sin^2 max; beyond +max: sin gamma <= sin max; below -max: sin gamma >= -sin max). */
static double tf_band_event(const tf_ctx *c, const double *y)
{
    double s = tf_band(c->m, y, NULL);
    switch (c->mode) {
    case 1: return s * s - TF_SIN_MAX * TF_SIN_MAX;
    case 2: return TF_SIN_MAX - s;
    case 3: return s + TF_SIN_MAX;
    default: return -1.0;
    }
}
#endif
static double tf_event(const tf_ctx *c, int e, const double *y, const double *f)
{
    const tf_model *m = c->m;
    switch (e) {
    case TF_KNOT: return c->knot_dir * (y[c->knot_axis] - c->knot);
#if TF_BAND
    case TF_BAND_EDGE: return tf_band_event(c, y);
#endif
    case 0: return (y[0] - m->goal[0]) * f[0] + (y[1] - m->goal[1]) * f[1];
    case 1: return m->xmin - y[0];
    case 2: return y[0] - m->xmax;
    case 3: return m->ymin - y[1];
    default: return y[1] - m->ymax;
    }
}

/* Cubic Hermite dense output of the components 0, 1, 2 (x, y, chi; and their derivatives) at
 * s in [0, 1]. */
static void tf_hermite(const double *y0, const double *f0, const double *y1, const double *f1,
                       double h, double s, double *p, double *dp)
{
    double s2 = s * s, s3 = s2 * s;
    double h00 = 2 * s3 - 3 * s2 + 1, h10 = s3 - 2 * s2 + s, h01 = -2 * s3 + 3 * s2, h11 = s3 - s2;
    double d00 = (6 * s2 - 6 * s) / h, d10 = 3 * s2 - 4 * s + 1, d01 = (-6 * s2 + 6 * s) / h, d11 = 3 * s2 - 2 * s;
    for (int i = 0; i < 3; i++) {
        p[i] = h00 * y0[i] + h10 * h * f0[i] + h01 * y1[i] + h11 * h * f1[i];
        dp[i] = d00 * y0[i] + d10 * f0[i] + d01 * y1[i] + d11 * f1[i];
    }
}

static double tf_event_hermite(const tf_ctx *c, int e, const double *y0, const double *f0,
                               const double *y1, const double *f1, double h, double s)
{
    double p[3], dp[3];
    tf_hermite(y0, f0, y1, f1, h, s, p, dp);
    return tf_event(c, e, p, dp);
}

/* The root in [0, h] of event e on the cubic Hermite interpolant of the step (Illinois regula
 * falsi; no evaluations of the right-hand side), with event(y0) < 0 <= event(y1). */
static double tf_hermite_root(const tf_ctx *c, int e, const double *y0, const double *f0,
                              const double *y1, const double *f1, double h)
{
    /* first guess on the Hermite interpolant (no evaluations of the right-hand side) */
    double a = 0.0, b = 1.0, ga = tf_event(c, e, y0, f0), gb = tf_event(c, e, y1, f1);
    double fa = ga, fb = gb, s = 0.0;
    int side = 0;
    for (int it = 0; it < TF_HERMITE_IT && b - a > TF_HERMITE_STOL; it++) {
        s = (a * fb - b * fa) / (fb - fa);
        if (!(s > a && s < b)) s = 0.5 * (a + b);
        double gs = tf_event_hermite(c, e, y0, f0, y1, f1, h, s);
        if (gs < 0) { a = s; fa = gs; if (side == -1) fb *= 0.5; side = -1; }
        else { b = s; fb = gs; if (side == 1) fa *= 0.5; side = 1; }
    }
    return h * 0.5 * (a + b);
}

/* Root of event e inside the step [t, t + h] from (y0, f0) to (y1, f1), with
 * event(y0) < 0 <= event(y1). The Hermite interpolant gives the first guess; the root is then
 * refined on phi(tau) = event(step(y0, tau)), true steps of the scheme, so that the event state is
 * as accurate as a step end. Returns tau; ye, fe get the state and its derivative there: the
 * evaluated point nearest the root or, with crossed, the first one found on the far side
 * (event >= 0), past the root by at most tol in time (and at least a few ulps). */
static double tf_locate(tf_ctx *c, int e, double t, const double *y0, const double *f0,
                        const double *y1, const double *f1, double h, double *ye, double *fe,
                        int crossed, double tol)
{
    const tf_model *m = c->m;
    int n = c->n;
    double ga = tf_event(c, e, y0, f0), gb = tf_event(c, e, y1, f1);
    double guess = tf_hermite_root(c, e, y0, f0, y1, f1, h);
    /* refinement on true steps */
    double lo = 0.0, hi = h, glo = ga, ghi = gb;
    double best = h, gbest = fabs(gb);
    int side;
    tol = fmax(tol, TF_EVENT_ULPS * DBL_EPSILON * (fabs(t) + fabs(h)));
    memcpy(ye, y1, n * sizeof(double));
    memcpy(fe, f1, n * sizeof(double));
    double tau = guess, yt[TF_NY_MAX], ft[TF_NY_MAX];
    side = 0;
    for (int it = 0; it < TF_EVENT_MAXIT; it++) {
        if (!(tau > lo && tau < hi)) tau = 0.5 * (lo + hi);
        tf_step(c, y0, f0, tau, yt);
        tf_f(m, TF_VM(c), yt, ft);
        c->nfev += 1;
        double g = tf_event(c, e, yt, ft);
        if (crossed ? (g >= 0 && tau < best)
                    : (fabs(g) < gbest || (fabs(g) == gbest && tau < best))) { /* keep the best point */
            best = tau; gbest = fabs(g);
            memcpy(ye, yt, n * sizeof(double));
            memcpy(fe, ft, n * sizeof(double));
        }
        if (g == 0.0) break;
        if (g < 0) { lo = tau; glo = g; if (side == -1) ghi *= 0.5; side = -1; }
        else { hi = tau; ghi = g; if (side == 1) glo *= 0.5; side = 1; }
        if (hi - lo <= tol) break;
        tau = (lo * ghi - hi * glo) / (ghi - glo);
    }
    return best;
}

/* Knot lines. Across a knot line of the terrain spline the third partials jump, so the right-hand
 * side (which holds second partials) has a kink there and a step across it loses the scheme's
 * order. The adaptive scheme therefore ends a step at the first knot line it would cross
 * (located like an event), so that every step lies inside one spline cell. The fixed-step
 * Kutta-Merson scheme is the paper's and is left as it is. */
static int tf_knot_between(const double *t, long nt, double a, double b, double *knot)
{
    /* the first interior knot strictly beyond a in the direction of b, if it is not beyond b */
    long l = tf_interval(t, nt, a);
    double k;
    if (b > a) {
        k = t[l + 1];
    } else {
        k = t[l];
        if (!(k < a)) k = t[l - 1];
    }
    if (k <= t[3] || k >= t[nt - 4]) return 0; /* the spline's ends are the terrain boundary */
    if (b > a ? (k <= b) : (k >= b)) { *knot = k; return 1; }
    return 0;
}

/* The crossing of the context's knot line inside the step: Newton's method on true steps,
 * phi(tau) = dir (y_axis(step(tau)) - knot) with phi' = dir f_axis, from the Hermite guess, aiming a
 * quarter of the tolerance past the root; ends on the far side within TF_KNOT_TOL h (else falls
 * back to the bracketing tf_locate). */
static double tf_knot_locate(tf_ctx *c, double t, const double *y, const double *f, const double *y1,
                             const double *f1, double h, double *ye, double *fe)
{
    double tau = tf_hermite_root(c, TF_KNOT, y, f, y1, f1, h);
    double margin = 0.25 * TF_KNOT_TOL * h;
    int ax = c->knot_axis;
    for (int it = 0; it < TF_KNOT_NEWTON_IT; it++) {
        tau = fmin(tau + margin, h);
        if (!(tau > 0)) break;
        tf_step(c, y, f, tau, ye);
        tf_f(c->m, TF_VM(c), ye, fe);
        c->nfev += 1;
        double g = c->knot_dir * (ye[ax] - c->knot), dg = c->knot_dir * fe[ax];
        if (g >= 0 && g <= TF_KNOT_TOL * h * dg) return tau;
        if (!(dg > 0)) break;
        tau -= g / dg;
    }
    return tf_locate(c, TF_KNOT, t, y, f, y1, f1, h, ye, fe, 1, TF_KNOT_TOL * h);
}

/* Truncates the trial adaptive step (y, f) -> (y1, f1) of size *hs at the first knot line it
 * crosses: returns 1 and replaces y1, f1, *hs if it crosses one. */
static int tf_knot_truncate(tf_ctx *c, double t, const double *y, const double *f, double *y1,
                            double *f1, double *hs)
{
    const tf_spline *sp[2];
    int ns = 0;
#if !TF_F_EXACT
    sp[ns++] = &c->m->F;
#endif
#if TF_M_KIND == 1
    sp[ns++] = &c->m->M;
#endif
    double tk = INFINITY, yk[TF_NY_MAX], fk[TF_NY_MAX], ye[TF_NY_MAX], fe[TF_NY_MAX];
    for (int i = 0; i < ns; i++)
        for (int axis = 0; axis < 2; axis++) {
            const double *kt = axis ? sp[i]->ty : sp[i]->tx;
            long nk = axis ? sp[i]->nty : sp[i]->ntx;
            double knot;
            if (y[axis] == y1[axis] || !tf_knot_between(kt, nk, y[axis], y1[axis], &knot)) continue;
            c->knot_axis = axis;
            c->knot = knot;
            c->knot_dir = y1[axis] > y[axis] ? 1.0 : -1.0;
            double tau = tf_knot_locate(c, t, y, f, y1, f1, *hs, ye, fe);
            if (tau < tk) {
                tk = tau;
                memcpy(yk, ye, sizeof yk);
                memcpy(fk, fe, sizeof fk);
            }
        }
    if (!(tk < *hs)) return 0;
    *hs = tk;
    memcpy(y1, yk, c->n * sizeof(double));
    memcpy(f1, fk, c->n * sizeof(double));
    return 1;
}

#if TF_BAND
/* The exterior penalty's band edge (Eq. 17 with w max(0, |gamma| - max)^2). The penalty is C^1 in
 * the state: H_chichi and so chi_dot (Eq. 30) jump where |gamma| = max, and a step across that
 * surface would lose the integrator's order (its error estimate, inflated by the jump, had the
 * controller shrink the steps a thousandfold). The adaptive integrator therefore steps mode by
 * mode: each step integrates one smooth piece (tf_f's mode), a step that leaves the piece is cut
 * where it leaves (an event, located on true steps of the same piece), and the next one starts
 * with the piece beyond. The piece of a state, from sin(gamma): */
static int tf_band_mode(const tf_model *m, const double *y)
{
    double s = tf_band(m, y, NULL);
    return s >= TF_SIN_MAX ? 2 : (s <= -TF_SIN_MAX ? 3 : 1);
}

/* Truncates the trial adaptive step (y, f) -> (y1, f1) of size *hs where it leaves the context's
 * piece: returns 1 and replaces y1, f1, *hs (the first point found past the edge, within
 * TF_KNOT_TOL h) if it leaves. */
static int tf_band_truncate(tf_ctx *c, double t, const double *y, const double *f, double *y1,
                            double *f1, double *hs)
{
    if (!(tf_band_event(c, y) < 0 && tf_band_event(c, y1) >= 0)) return 0;
    double ye[TF_NY_MAX], fe[TF_NY_MAX];
    *hs = tf_locate(c, TF_BAND_EDGE, t, y, f, y1, f1, *hs, ye, fe, 1, TF_KNOT_TOL * *hs);
    memcpy(y1, ye, c->n * sizeof(double));
    memcpy(f1, fe, c->n * sizeof(double));
    return 1;
}

/* At an accepted step's end on the band edge: the context takes the piece beyond, f1 its rate, and
 * the variational states (y[4..7] = d(x, y, chi, J)/d chi0) the jump of the flow's derivative at a
 * transversal crossing of the surface s(z) = sin(gamma) = +-sin(max) (the saltation matrix):
 * dz+ = dz- + (f+ - f-) (grad s . dz-) / (grad s . f-). */
static void tf_band_switch(tf_ctx *c, double *y1, double *f1)
{
    double fm[TF_NY_MAX], grad[3];
    memcpy(fm, f1, c->n * sizeof(double));
    double s = tf_band(c->m, y1, grad);
    c->mode = c->mode == 1 ? (s > 0 ? 2 : 3) : 1;
    tf_f(c->m, TF_VM(c), y1, f1);
    c->nfev += 1;
    if (!c->var) return;
    double den = grad[0] * fm[0] + grad[1] * fm[1] + grad[2] * fm[2];
    double num = grad[0] * y1[4] + grad[1] * y1[5] + grad[2] * y1[6];
    if (den == 0.0) return; /* tangential: no transversal crossing, no jump to take */
    for (int i = 0; i < 4; i++) y1[4 + i] += (f1[i] - fm[i]) * num / den;
    tf_f(c->m, TF_VM(c), y1, f1);
    c->nfev += 1;
}
#endif

/* ------------------------------------------------------------------ one trajectory */
static int tf_finite(const double *v, int n)
{
    for (int i = 0; i < n; i++) if (!isfinite(v[i])) return 0;
    return 1;
}

/* Row layout of the path buffer: t, x, y, chi, J[, dx, dy, dchi, dJ]. */
static int tf_store(double *buf, long cap, long *count, int width, double t, const double *y)
{
    if (!buf) return 1;
    if (*count >= cap) return 0;
    double *row = buf + (*count) * width;
    row[0] = t;
    memcpy(row + 1, y, (width - 1) * sizeof(double));
    (*count)++;
    return 1;
}

#if TF_LEGENDRE
/* H_chichi (Eq. 30, with the costates of H = 0, H_chi = 0) at the state y: the heading rate
 * divides by it, so an Euler solution cannot be continued where it reaches zero. */
static double tf_hcc(const tf_model *m, const double *y)
{
    double out;
    casadi_real *res[1] = {&out};
    tf_call_on_jet(m, tfg_hcc, y, res);
    return out;
}
#endif

/* Integrates one Euler solution from chi0. Returns the status (TF_CLOSEST .. TF_BUFFER_FULL);
 * *reason gets TF_OK or why it failed; approaches rows are (t, x, y, miss, J). final gets
 * (t, y...) at the end; start is (x0, y0). */
static int tf_trajectory(const tf_model *m, const tf_options *o, const double *start, double chi0,
                         double *buf, long cap, long *count, int *reason, long *nfev, int *n_app,
                         double *app, double *final)
{
    tf_ctx c = {m, o, o->variational ? 8 : 4, o->variational, 0, 0, 0.0, 1.0};
    int n = c.n, width = n + 1;
    double y[TF_NY_MAX] = {0}, f[TF_NY_MAX], y1[TF_NY_MAX], f1[TF_NY_MAX];
    double ye[TF_NY_MAX], fe[TF_NY_MAX], yb[TF_NY_MAX], fb[TF_NY_MAX];
    int status = -1;
    double t = 0.0, h = o->dt, tend = 0.0;
    long steps = 0;
    *count = 0;
    *n_app = 0;
    *reason = TF_OK;
    y[0] = start[0];
    y[1] = start[1];
    y[2] = chi0;
    y[3] = 0.0;
    if (c.var) { y[4] = 0.0; y[5] = 0.0; y[6] = 1.0; y[7] = 0.0; }
#if TF_BAND
    if (o->scheme != TF_KUTTA_MERSON) c.mode = tf_band_mode(m, y);
#endif
    tf_f(m, TF_VM(&c), y, f);
    c.nfev = 1;
    if (!tf_store(buf, cap, count, width, t, y)) { status = TF_BUFFER_FULL; goto done; }
    if (!tf_finite(f, n)) { status = TF_FAILED; *reason = TF_NONFINITE; goto done; }
    while (status < 0) {
#if TF_BAND
        int band = 0;
#endif
#if !TF_F_EXACT || TF_M_KIND == 1
        int knot_cut = 0;
        double cell[2];
#endif
        if (steps >= o->max_steps) { status = TF_FAILED; *reason = TF_MAXSTEPS; tend = t; break; }
        if (*o->stop) { status = TF_FAILED; *reason = TF_STOPPED; tend = t; break; }
        int last = 0;
        double tn;
        if (o->scheme == TF_KUTTA_MERSON) {
            tn = (double)(steps + 1) * o->dt; /* nodes at i * dt exactly: no drift */
        } else {
            tn = t + h;
        }
        if (tn >= o->t_max * (1.0 - TF_EVENT_ULPS * DBL_EPSILON)) { tn = o->t_max; last = 1; }
        double hs = tn - t;
        if (o->scheme == TF_KUTTA_MERSON) {
            tf_step(&c, y, f, hs, y1);
        } else {
            double K[6][TF_NY_MAX];
            if (hs <= TF_UNDERFLOW_ULPS * DBL_EPSILON * fabs(t)) { status = TF_FAILED; *reason = TF_UNDERFLOW; tend = t; break; }
#if !TF_F_EXACT || TF_M_KIND == 1
            /* the step's cell: the one the path enters from y (y may lie on a knot line) */
            cell[0] = y[0] + TF_CELL_NUDGE * hs * f[0];
            cell[1] = y[1] + TF_CELL_NUDGE * hs * f[1];
            tf_cell_of = cell;
#endif
            tf_dp_step(m, TF_VM(&c), n, y, f, hs, y1, K);
            c.nfev += 5;
            if (tf_finite(y1, n)) { tf_f(m, TF_VM(&c), y1, f1); c.nfev += 1; }
            else for (int i = 0; i < n; i++) f1[i] = NAN;
#if !TF_F_EXACT || TF_M_KIND == 1
            /* A trial step across a knot line is cut at the line before its error is judged: the
             * kink inside it would inflate the estimate and have the step rejected over and over
             * (measured on two-hills: 8.8 rejections per crossing, half of all evaluations). The
             * cut step lies inside one spline cell, and its own error estimate decides. */
            if (tf_finite(y1, n) && tf_finite(f1, n) && tf_knot_truncate(&c, t, y, f, y1, f1, &hs)) {
                tn = t + hs;
                last = 0;
                knot_cut = 1;
                tf_dp_step(m, TF_VM(&c), n, y, f, hs, y1, K); /* the located step again, with its stages */
                tf_f(m, TF_VM(&c), y1, f1);
                c.nfev += 6;
            }
#endif
#if TF_BAND
            band = c.mode && tf_finite(y1, n) && tf_finite(f1, n) && tf_band_truncate(&c, t, y, f, y1, f1, &hs);
            if (band) {
                tn = t + hs;
                last = 0;
                tf_dp_step(m, TF_VM(&c), n, y, f, hs, y1, K);
                tf_f(m, TF_VM(&c), y1, f1);
                c.nfev += 6;
            }
#endif
            /* error norm over (x, y, chi, J) only: the step sequence does not depend on whether
             * the variational equations are integrated */
            double err = 0.0;
            for (int i = 0; i < 4; i++) {
                double e = 0.0;
                for (int r = 0; r < 6; r++) e += DP_E[r] * K[r][i];
                e = hs * (e + DP_E[6] * f1[i]);
                double sc = o->atol + o->rtol * fmax(fabs(y[i]), fabs(y1[i]));
                err += (e / sc) * (e / sc);
            }
            err = sqrt(err / 4.0);
            if (!isfinite(err)) err = TF_ERR_NONFINITE;
            double fac = err > 0 ? TF_SAFETY * pow(err, -0.2) : TF_FAC_MAX;
            if (err > 1.0) { h = hs * fmax(TF_FAC_MIN, fmin(1.0, fac)); steps++; continue; }
            h = hs * fmax(TF_FAC_MIN, fmin(TF_FAC_MAX, fac));
#if TF_BAND
            if (band) tf_band_switch(&c, y1, f1);
#endif
        }
        steps++;
        if (o->scheme == TF_KUTTA_MERSON) {
            if (tf_finite(y1, n)) tf_f(m, TF_VM(&c), y1, f1);
            else for (int i = 0; i < n; i++) f1[i] = NAN;
            c.nfev += 1;
        }
        if (!tf_finite(y1, n) || !tf_finite(f1, n)) { status = TF_FAILED; *reason = TF_NONFINITE; tend = t; break; }
#if TF_LEGENDRE
        /* stop at the last node where Legendre-Clebsch held (H_chichi > margin L) rather than step on
         * through the singular heading rate: such a path is no extremal beyond it */
        if (!(tf_hcc(m, y1) > TF_LEGENDRE_MARGIN * f1[3])) { /* f1[3] = L at y1 */
            status = TF_FAILED; *reason = TF_LEGENDRE_FAILS; tend = t; break;
        }
#endif
        /* events in (t, tn] */
        double tau_term = INFINITY;
        int term = -1;
        for (int e = 1; e < TF_NEVENT; e++) {
            if (tf_event(&c, e, y, f) < 0 && tf_event(&c, e, y1, f1) >= 0) {
                double tau = tf_locate(&c, e, t, y, f, y1, f1, hs, ye, fe, 0, 0.0);
                if (tau < tau_term) { tau_term = tau; term = e; memcpy(yb, ye, sizeof ye); memcpy(fb, fe, sizeof fe); }
            }
        }
        if (tf_event(&c, 0, y, f) < 0 && tf_event(&c, 0, y1, f1) >= 0) {
            double tau = tf_locate(&c, 0, t, y, f, y1, f1, hs, ye, fe, 0, 0.0);
            if (tau <= tau_term) {
                if (*n_app < o->max_approaches) {
                    double *row = app + 5 * (*n_app);
                    double speed = hypot(fe[0], fe[1]);
                    row[0] = t + tau;
                    row[1] = ye[0];
                    row[2] = ye[1];
                    /* signed miss across the path, positive with the goal to the left */
                    row[3] = (fe[0] * (m->goal[1] - ye[1]) - fe[1] * (m->goal[0] - ye[0])) / speed;
                    row[4] = ye[3];
                }
                (*n_app)++;
                if (o->stop_after > 0 && *n_app >= o->stop_after) { tau_term = tau; term = 0; memcpy(yb, ye, sizeof ye); }
            }
        }
        if (term >= 0) {
            tend = t + tau_term;
            if (!tf_store(buf, cap, count, width, tend, yb)) { status = TF_BUFFER_FULL; break; }
            memcpy(y, yb, sizeof y);
            status = term == 0 ? TF_CLOSEST : TF_LEFT;
            break;
        }
#if !TF_F_EXACT || TF_M_KIND == 1
        tf_cell_of = NULL;
        if (knot_cut) { tf_f(m, TF_VM(&c), y1, f1); c.nfev += 1; } /* the next step's first stage, in its own cell */
#endif
        t = tn;
        memcpy(y, y1, sizeof y);
        memcpy(f, f1, sizeof f);
        if (!tf_store(buf, cap, count, width, t, y)) { status = TF_BUFFER_FULL; break; }
        if (last) { status = TF_TIME; tend = t; }
    }
done:
    tf_cell_of = NULL;
    final[0] = tend;
    memcpy(final + 1, y, n * sizeof(double));
    *nfev = c.nfev;
    return status;
}

/* ------------------------------------------------------------------ entry points */
/* Integrates n Euler solutions into one shared path buffer (rows of width 5, or 9 with the
 * variational equations; trajectory i occupies rows offset[i] .. offset[i] + count[i] - 1).
 * buf may be NULL (no paths kept). start is (x0, y0). Returns the number of trajectories
 * finished: fewer than n when the buffer filled up (call again for the rest). final: n rows of
 * (t, y[0..nstate-1]) with nstate = 4 or 8. */
int tf_run(const tf_model *m, const tf_options *o, const double *start, int n, const double *chi0,
           double *buf, long cap, long *offset, long *count, int *status, int *reason, long *nfev,
           int *n_app, double *app, double *final)
{
    long used = 0;
    int width = o->variational ? 9 : 5, nfin = o->variational ? 9 : 5;
    for (int i = 0; i < n; i++) {
        double *fin = final + (long)i * nfin;
        offset[i] = used;
        if (*o->stop) { /* stopped: the rest are failed, with no rows */
            count[i] = 0; status[i] = TF_FAILED; reason[i] = TF_STOPPED; nfev[i] = 0; n_app[i] = 0;
            continue;
        }
        int st = tf_trajectory(m, o, start, chi0[i], buf ? buf + used * width : 0, cap - used, count + i,
                               reason + i, nfev + i, n_app + i, app + (long)i * 5 * o->max_approaches, fin);
        if (st == TF_BUFFER_FULL) return i;
        status[i] = st;
        used += count[i];
    }
    return n;
}

/* tf_run without paths (buf = 0) on nthreads threads; stop_each (may be NULL) gives each heading
 * its own stop_after (overriding o->stop_after). The headings are handed out one at a time
 * from a shared counter (dynamic scheduling: their costs differ by an order of magnitude, so
 * contiguous slices leave one thread idle). Each heading is computed exactly as by tf_run (same
 * code, same order of operations, own output rows), so the results are bitwise those of one
 * thread whatever the assignment. */
typedef struct {
    const tf_model *m;
    const tf_options *o;
    const double *start, *chi0;
    const int *stop_each;
    int n;
    int next;  /* the next heading to hand out (__atomic builtins) */
    long *count, *nfev;
    int *status, *reason, *n_app;
    double *app, *final;
} tf_pool;

static void *tf_pool_run(void *arg)
{
    tf_pool *s = (tf_pool *)arg;
    int nfin = s->o->variational ? 9 : 5;
    for (;;) {
        int i = __atomic_fetch_add(&s->next, 1, __ATOMIC_RELAXED);
        if (i >= s->n) break;
        if (*s->o->stop) { s->status[i] = TF_FAILED; s->reason[i] = TF_STOPPED; continue; }
        tf_options oi = *s->o;
        if (s->stop_each) oi.stop_after = s->stop_each[i];
        s->status[i] = tf_trajectory(s->m, &oi, s->start, s->chi0[i], 0, 0, s->count + i, s->reason + i,
                                     s->nfev + i, s->n_app + i, s->app + (long)i * 5 * s->o->max_approaches,
                                     s->final + (long)i * nfin);
    }
    return 0;
}

#define TF_MAX_THREADS 64
int tf_run_threads(const tf_model *m, const tf_options *o, const double *start, int n, const double *chi0,
                   const int *stop_each, long *count, int *status, int *reason, long *nfev, int *n_app,
                   double *app, double *final, int nthreads)
{
    pthread_t th[TF_MAX_THREADS];
    int started[TF_MAX_THREADS];
    tf_pool pool = {m, o, start, chi0, stop_each, n, 0, count, nfev, status, reason, n_app, app, final};
    if (nthreads > TF_MAX_THREADS) nthreads = TF_MAX_THREADS;
    if (nthreads > n) nthreads = n;
    if (nthreads < 1) nthreads = 1;
    /* the calling thread works too; a thread that cannot start is simply not needed */
    for (int k = 1; k < nthreads; k++) started[k] = pthread_create(&th[k], 0, tf_pool_run, &pool) == 0;
    tf_pool_run(&pool);
    for (int k = 1; k < nthreads; k++)
        if (started[k]) pthread_join(th[k], 0);
    return n;
}

/* The JET3 vector (28 per point) of the fields at n points; order 2 or 3 (of F). */
void tf_eval_fields(const tf_model *m, int n, const double *xy, int order, double *out)
{
    for (int i = 0; i < n; i++) tf_fields(m, xy[2 * i], xy[2 * i + 1], order, out + (long)i * TF_NJET3);
}

/* A spline's jet (10 per point: to third order) at n points: which = 0 for F, 1 for M. */
void tf_eval_spline(const tf_model *m, int which, int n, const double *xy, double *out)
{
    const tf_spline *s = which ? &m->M : &m->F;
    for (int i = 0; i < n; i++) tf_spline_jet(s, xy[2 * i], xy[2 * i + 1], 3, out + (long)i * 10);
}

/* The right-hand side at n states (x, y, chi, J[, dx, dy, dchi, dJ]); var selects the variational
 * system (width 8) over the plain one (width 4). */
void tf_eval_rhs(const tf_model *m, int var, int n, const double *y, double *out)
{
    int w = var ? 8 : 4;
    for (int i = 0; i < n; i++) tf_f(m, var, y + (long)i * w, out + (long)i * w);
}

/* ------------------------------------------------------------------ the interrupt guard */
/* Python runs its signal handlers only between bytecodes of the main thread, never while that
 * thread is in a compiled call. tf_guard(flag) puts a handler in front of Python's for SIGINT
 * and SIGTERM (only where a handler is installed: an ignored or default signal keeps its
 * disposition): it sets *flag, which stops the call within one step, and then calls Python's
 * own handler, so that the interrupt is raised when the call returns. tf_guard(0) puts Python's
 * handlers back. Called by the main thread only, around each call (four sigaction calls). */
static volatile int *tf_guard_flag;
static struct sigaction tf_guard_old[2];
static int tf_guard_set[2];
static const int tf_guard_signals[2] = {SIGINT, SIGTERM};

static void tf_guard_handler(int sig)
{
    int k = sig == SIGTERM;
    if (tf_guard_flag) *tf_guard_flag = 1;
    if (tf_guard_old[k].sa_flags & SA_SIGINFO) {
        if (tf_guard_old[k].sa_sigaction) tf_guard_old[k].sa_sigaction(sig, 0, 0);
    } else if (tf_guard_old[k].sa_handler != SIG_DFL && tf_guard_old[k].sa_handler != SIG_IGN) {
        tf_guard_old[k].sa_handler(sig);
    }
}

void tf_guard(volatile int *flag)
{
    for (int k = 0; k < 2; k++) {
        if (flag) {
            struct sigaction now;
            if (sigaction(tf_guard_signals[k], 0, &tf_guard_old[k]) != 0) continue;
            void (*h)(int) = tf_guard_old[k].sa_handler;
            if (!(tf_guard_old[k].sa_flags & SA_SIGINFO) && (h == SIG_DFL || h == SIG_IGN)) continue;
            now = tf_guard_old[k];
            now.sa_flags &= ~SA_SIGINFO;
            now.sa_handler = tf_guard_handler;
            sigfillset(&now.sa_mask);
            tf_guard_flag = flag;
            tf_guard_set[k] = sigaction(tf_guard_signals[k], &now, 0) == 0;
        } else if (tf_guard_set[k]) {
            sigaction(tf_guard_signals[k], &tf_guard_old[k], 0);
            tf_guard_set[k] = 0;
        }
    }
    if (!flag) tf_guard_flag = 0;
}

/* The sizes of the structures shared with Python (indirect/kernel.py compares them with its
 * ctypes mirrors at load: a mismatch is an error there, not silent memory corruption). */
void tf_struct_sizes(long *out)
{
    out[0] = (long)sizeof(tf_spline);
    out[1] = (long)sizeof(tf_model);
    out[2] = (long)sizeof(tf_options);
}
