"""Compiling generated C into cached shared libraries, for both engines' compiled code (the
indirect engine's Euler kernel, :mod:`indirect.kernel`; the direct engine's defect and point
functions, :mod:`ocp.direct.compiled`).

:func:`build_library` keys a library by the SHA-256 of its source, its flags and (for a build
with ``-march=native``) the CPU, keeps it under :func:`cache_dir`, and builds it in a temporary
directory renamed into place, so parallel builders (sweep workers, threads) never clash and a
half-written library is never loaded. The compiler is ``$CC``, else ``gcc`` or ``cc`` on PATH.
"""
import functools
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
from pathlib import Path

from .io import atomic_write_text

COMPILED = os.environ.get("TFCHECK_COMPILED", "1") != "0"  # TFCHECK_COMPILED=0: the engines' optional
#   compiled code (the direct engine's defect and point functions, the indirect engine's path
#   checks) is not built, their CasADi forms run (bitwise the same numbers); the indirect engine's
#   kernel is not optional in this sense (its fallback is the reference shooter, `shooter=`)
NATIVE_FLAG = "-march=native"  # a build with it also depends on the CPU (part of the cache key)
BITWISE_FLAGS = ("-O2", "-std=c99", "-ffp-contract=off", "-fPIC", "-shared")  # for CasADi's generated C
#   of an SX function: no FMA contraction, no fast-math, so the compiled operations round as
#   CasADi's virtual machines do (bitwise equal: tests/test_direct.py, tests/test_conditions.py)


class CompilerNotFoundError(RuntimeError):
    """No C compiler: ``$CC`` unset and neither gcc nor cc on PATH (or ``$CC`` not found)."""


def find_compiler(what="the compiled code", without=""):
    """The C compiler command: ``$CC`` if set, else ``gcc`` or ``cc`` on PATH; raises
    :class:`CompilerNotFoundError` naming what is missing, ``what`` needed it and (``without``)
    what works without one."""
    cand = [os.environ["CC"]] if os.environ.get("CC") else ["gcc", "cc"]
    for c in cand:
        path = shutil.which(c)
        if path:
            return path
    raise CompilerNotFoundError(f"{what} needs a C compiler, but none of {', '.join(cand)} is on PATH "
                                "(install gcc or set CC)" + (f"; {without}" if without else ""))


def cache_dir():
    """Where compiled libraries are kept: ``$TFCHECK_CACHE`` or ``~/.cache/tfcheck``."""
    d = os.environ.get("TFCHECK_CACHE")
    return Path(d) if d else Path.home() / ".cache" / "tfcheck"


def _cpu_signature():
    """What a -march=native build depends on: the machine type and the CPU's model and flags."""
    sig = platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith(("model name", "flags", "Features", "CPU part")):
                    sig += line
                if line.strip() == "":
                    break  # the first processor is enough
    except OSError:
        sig += platform.processor()
    return sig


def build_library(source, flags, prefix, fallback_flags=None, what="the compiled code", without=""):
    """Path of the shared library compiled from ``source`` with ``flags`` (then, if that fails,
    ``fallback_flags`` when given: e.g. without ``-march=native``), cached as
    ``cache_dir()/prefix-<key>.so``. Raises :class:`CompilerNotFoundError`, or RuntimeError with
    the compiler's output when every attempt fails."""
    flags = tuple(flags)
    parts = [source, *flags] + ([_cpu_signature()] if NATIVE_FLAG in flags else [])
    key = hashlib.sha256("\0".join(parts).encode()).hexdigest()[:24]
    d = cache_dir()
    lib = d / f"{prefix}-{key}.so"
    if lib.is_file():
        return lib
    cc = find_compiler(what, without)
    d.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=d, prefix=".build-") as tmp:
        src = Path(tmp) / f"{prefix}-{key}.c"
        src.write_text(source)
        out = Path(tmp) / f"{prefix}.so"
        for fl in [flags] + ([tuple(fallback_flags)] if fallback_flags is not None else []):
            res = subprocess.run([cc, *fl, "-o", str(out), str(src), "-lm"], capture_output=True, text=True)
            if res.returncode == 0:
                break
        else:
            raise RuntimeError(f"compiling {what} failed ({cc}):\n{res.stderr[-4000:]}")
        os.replace(out, lib)
    return lib


def bitwise_library(source, prefix, what):
    """:func:`build_library` of ``source`` with :data:`BITWISE_FLAGS`, or None without a compiler
    or when the build fails (the caller then keeps its CasADi forms)."""
    try:
        return build_library(source, BITWISE_FLAGS, prefix, what=what)
    except (CompilerNotFoundError, RuntimeError, OSError):
        return None


def functions_source(functions, prefix, what):
    """The C translation unit of the CasADi ``functions`` (CasADi's code generator)."""
    import casadi as ca
    cg = ca.CodeGenerator(f"tf_{prefix}", {"with_header": False})
    for f in functions:
        cg.add(f)
    return f"/* tfcheck {what}, generated with CasADi {ca.__version__} */\n" + cg.dump()


def compile_functions(functions, prefix, what):
    """The CasADi ``functions`` generated to C, built by :func:`bitwise_library` and loaded as
    ``casadi.external`` (the same names, inputs and outputs, bitwise the same numbers), or None
    without a compiler or when the build fails."""
    import casadi as ca
    lib = bitwise_library(functions_source(functions, prefix, what), prefix, what)
    return None if lib is None else tuple(ca.external(f.name(), str(lib)) for f in functions)


_GENERATOR_PACKAGES = ("ocp", "indirect")  # the packages whose code generated C is made from


@functools.cache
def generator_digest():
    """SHA-256 (hex) of CasADi's version and of every .py and .c file of the ``ocp`` and
    ``indirect`` packages (path and content): the code every generated source is made by. Read
    once per process (about 40 files, 1-2 ms)."""
    import casadi
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256(f"casadi {casadi.__version__}".encode())
    for pkg in _GENERATOR_PACKAGES:
        for f in sorted((root / pkg).rglob("*")):
            if f.suffix in (".py", ".c") and "__pycache__" not in f.parts:
                h.update(b"\0" + str(f.relative_to(root)).encode() + b"\0" + f.read_bytes())
    return h.hexdigest()


def memo_library(inputs, prefix, make_source, build, flags=BITWISE_FLAGS):
    """``build(make_source())`` (a library path, or None), remembered across processes: the
    library built for ``inputs`` -- a string naming everything the generated source depends on
    besides :func:`generator_digest` (the case's kind of terrain and winds, the heading-rate
    law, the compiler flags and, for -march=native, the CPU) -- is noted in
    ``cache_dir()/memo/<prefix>-<key>``, and a later call with the same inputs and the same
    engine code loads that library without generating its source (which took 24 ms for the
    indirect kernel and 11 ms for the path checks, per run). A note whose library is gone is
    ignored; the note is written atomically, after the library exists. ``flags``: those ``build``
    compiles with (with :data:`NATIVE_FLAG`, the CPU is part of the key, as in
    :func:`build_library`)."""
    parts = [generator_digest(), prefix, inputs, *flags] + ([_cpu_signature()] if NATIVE_FLAG in flags else [])
    key = hashlib.sha256("\0".join(parts).encode()).hexdigest()[:24]
    note = cache_dir() / "memo" / f"{prefix}-{key}"
    try:
        lib = cache_dir() / note.read_text().strip()
        if lib.is_file():
            return lib
    except OSError:
        pass
    lib = build(make_source())
    if lib is not None:
        try:
            atomic_write_text(note, Path(lib).name + "\n")
        except OSError:  # a read-only cache: the library is still used, only not remembered
            pass
    return lib
