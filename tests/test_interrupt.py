"""Every long loop is bounded and interruptible: the compiled kernel's step budget, and Ctrl-C
(SIGINT) and SIGTERM stopping a command mid-kernel with exit code 130.

The signal tests run a child that enters ``tfcheck``'s own ``main`` (its SIGTERM handler, its
exit codes) with a command that makes one kernel call long on purpose: a step budget of 1e12
and 1e9 Kutta-Merson steps per T_ref, hours of compiled work. Today's kernel holds the main
thread for the whole call, where Python's handlers never run, so the child would outlive
WAIT_SECONDS."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from indirect.kernel import EulerKernel
from ocp.case import load_case

ROOT = Path(__file__).resolve().parents[1]
# How long the test waits for the interrupted child before calling it hung (a failure, not a
# timing claim: the child ends within milliseconds of the signal; this bounds a loaded machine)
WAIT_SECONDS = 30.0
SETTLE_SECONDS = 0.5  # after the child says it is about to call the kernel, it is inside it

CHILD = r"""
import signal
import sys
import numpy as np
# Ctrl-C's handler, as in a terminal (a child of a background job inherits SIGINT ignored)
signal.signal(signal.SIGINT, signal.default_int_handler)
from compare import cli
from indirect.kernel import EulerKernel
from ocp.case import load_case

def hang(args):
    k = EulerKernel(load_case("two-hills"))
    k.max_steps = 10 ** 12
    print("ready", flush=True)
    if sys.argv[1] == "misses":  # the threaded batch without paths
        k.misses(np.linspace(-1.0, 1.0, 8), steps=10 ** 9, t_max=1e6)
    else:  # one trajectory into a path buffer
        k.fan([0.3], steps=10 ** 9, t_max=1e6)
    print("returned", flush=True)
    return 0

cli.COMMANDS["cases"] = hang
sys.exit(cli.main(["cases"]))
"""


@pytest.mark.parametrize("signum, call", [(signal.SIGINT, "misses"), (signal.SIGTERM, "fan"),
                                          (signal.SIGINT, "fan"), (signal.SIGTERM, "misses")])
def test_a_signal_mid_kernel_ends_the_command_with_exit_130(signum, call):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", CHILD, call], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=env, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(SETTLE_SECONDS)
        assert proc.poll() is None  # still inside the long call
        sent = time.monotonic()
        proc.send_signal(signum)
        code = proc.wait(WAIT_SECONDS)
        latency = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    out, err = proc.stdout.read(), proc.stderr.read()
    assert code == 130, (code, err)
    assert "returned" not in out  # the call was stopped, not finished
    assert "interrupted" in err and "Traceback" not in err
    print(f"{signal.Signals(signum).name} during {call}: exit after {latency:.3f} s")


def test_the_step_budget_ends_a_trajectory_as_failed_with_its_reason():
    """A trajectory that needs more steps than its budget ends at it: status failed, the reason
    named, exactly max_steps Kutta-Merson steps taken (rows = start + one per step)."""
    k = EulerKernel(load_case("two-hills"))
    full = k.shoot(0.3)
    assert full.status == "closest" and len(full.t) > 40
    k.max_steps = 20
    tr = k.shoot(0.3)
    assert tr.status == "failed" and "step budget" in tr.message
    assert len(tr.t) == 21
    assert tr.t[-1] == pytest.approx(20 * k.T_ref / 100, rel=1e-12)
    m = k.misses([0.1, 0.3, 0.5], integrator="adaptive")
    assert list(m["status"]) == [3, 3, 3]  # "failed" (indirect.trajectory.STATUSES)



def test_the_search_stops_at_its_shot_budget_with_a_failure_status():
    """The scan alone integrates DEFAULT_SCAN headings: a budget below it ends the search at
    once with status -3 and the count; a budget of the search's own count finds the same."""
    from indirect.search import DEFAULT_SCAN, find_extremals
    k = EulerKernel(load_case("two-hills"))
    r = find_extremals(k, max_shots=DEFAULT_SCAN - 1)
    assert (r.success, r.status, r.extremals, r.nshots) == (False, -3, [], 0)
    assert "shot budget" in r.message and f"max_shots = {DEFAULT_SCAN - 1}" in r.message
    full = find_extremals(k)
    assert full.status == 0
    again = find_extremals(k, max_shots=full.nshots + 10)  # a budget just above what the search took
    assert [h.chi0 for h in again.extremals] == [h.chi0 for h in full.extremals]


DIRECT_CHILD = r"""
import signal, sys
def interrupt(signum, frame):
    raise KeyboardInterrupt
signal.signal(signal.SIGTERM, interrupt)  # as tfcheck's main does
signal.signal(signal.SIGINT, signal.default_int_handler)
from ocp.case import load_case
from ocp.direct.transcription import DirectProblem
p = DirectProblem(load_case("jacksboro"), intervals=400, max_iter=10 ** 6,  # a solve that never ends
                  ipopt_options={"tol": 1e-300, "acceptable_iter": 0})
print("ready", flush=True)
try:
    s = p.solve()
except KeyboardInterrupt:
    sys.exit(130)
print("returned", s.status, flush=True)
"""


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_inside_an_ipopt_solve_in_the_main_thread_is_raised_not_a_failed_start(signum):
    """CasADi catches a KeyboardInterrupt raised inside IPOPT's Python callbacks and returns the
    status NonIpopt_Exception_Thrown; the solve raises it again (ocp.interrupts.raised_after)."""
    proc = subprocess.Popen([sys.executable, "-c", DIRECT_CHILD], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env={**os.environ, "PYTHONPATH": str(ROOT), "TFCHECK_THREADS": "1"}, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(SETTLE_SECONDS)
        assert proc.poll() is None
        proc.send_signal(signum)
        code = proc.wait(WAIT_SECONDS)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert code == 130, (proc.stdout.read(), proc.stderr.read()[-500:])
