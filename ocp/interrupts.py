"""Interrupts during compiled solves that call back into Python.

An IPOPT solve calls Python (the derivative callbacks); a KeyboardInterrupt raised by a signal
handler inside one of them is caught by CasADi, which ends the solve with the status
NonIpopt_Exception_Thrown and returns normally: the interrupt would become a failed start and
the run would go on. :func:`raised_after` keeps it: within its block, SIGINT and SIGTERM (where
Python handles them) are recorded and stop the solve; when the block ends the interrupt is raised
again, as KeyboardInterrupt, where nothing swallows it.
"""
import contextlib
import signal
import threading

SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def raised_after():
    """Run the block with SIGINT and SIGTERM recorded (and raised inside it, which stops a solve);
    raise KeyboardInterrupt after it if one arrived. Only Python's main thread receives signals:
    elsewhere the block runs as it is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got = []

    def record(signum, frame):
        got.append(signum)
        raise KeyboardInterrupt
    previous = {s: signal.getsignal(s) for s in SIGNALS}
    for s, h in previous.items():
        if callable(h):
            signal.signal(s, record)
    try:
        yield
    finally:
        for s, h in previous.items():
            if callable(h):
                signal.signal(s, h)
    if got:
        raise KeyboardInterrupt
