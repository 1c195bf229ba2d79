"""A child process that draws a case's figures, started before the engines so that matplotlib's
import runs on the core the run's start leaves idle.

``tfcheck run`` spends 0.25-0.35 s importing matplotlib and loading its fonts before the first
figure; in the parent that time is on the critical path, after the engines. A
:class:`FigureWorker` starts a fresh interpreter (``python -m compare.figures.worker``: a plain
subprocess, not :mod:`multiprocessing`, so the caller's main module is never imported again)
that imports matplotlib and draws one small sheet while the parent imports the engines and
loads the case. When the result is ready, :meth:`FigureWorker.draw_case` sends it over a pipe
and the child runs :func:`compare.figures.case.draw_case` on it: the same code on the same data, so
the files are bytewise those the parent would write. If the child cannot start, dies, or fails,
the parent draws the figures itself and says nothing: the worker changes when the figures are
drawn, never what they are.

Frames on the pipes: an 8-byte big-endian length, then a pickle (the parent's own data; the
child reads nothing else)."""
import os
import pickle
import struct
import subprocess
import sys
from pathlib import Path

_HEADER = struct.Struct(">Q")


def _send(stream, obj):
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_HEADER.pack(len(data)) + data)
    stream.flush()


def _receive(stream):
    head = stream.read(_HEADER.size)
    if len(head) < _HEADER.size:
        raise EOFError("the other end closed the pipe")
    (n,) = _HEADER.unpack(head)
    data = stream.read(n)
    if len(data) < n:
        raise EOFError("the other end closed the pipe mid-frame")
    return pickle.loads(data)


class FigureWorker:
    """``with FigureWorker() as w: ... w.draw_case(result, out_dir, formats, dpi)``: the figures
    of :func:`compare.figures.case.draw_case`, drawn in a child process started at construction (see
    the module docstring). Leaving the block ends the child. ``draw_case`` falls back to drawing
    in this process when the child is not there or fails; ``fell_back`` counts those times.

    ``draw_ahead(partial, out_dir, formats, dpi, stems)`` has the child start on some figures
    before the result is complete (those of the indirect engine alone, while the direct engine
    finishes: :data:`compare.figures.case.INDIRECT_STEMS`); ``draw_case`` then draws the others and
    collects both."""

    def __init__(self):
        self.fell_back = 0
        self._ahead = None  # (out_dir, formats, dpi, stems) sent ahead, its reply not read yet
        root = str(Path(__file__).resolve().parent.parent)  # the folder holding the compare package
        env = dict(os.environ)
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        try:
            self._proc = subprocess.Popen([sys.executable, "-m", "compare.figures.worker"], stdin=subprocess.PIPE,
                                          stdout=subprocess.PIPE, env=env)
        except OSError:
            self._proc = None

    @property
    def process(self):
        """The child process (a ``subprocess.Popen``), None once it has ended or where it could
        not start (the figures are then drawn here)."""
        return self._proc

    def draw_ahead(self, partial, out_dir, formats=("png",), dpi=None, stems=()):
        """Send the figures ``stems`` of ``partial`` (a result with the sections those figures
        read, and figure_data) to the child to draw now; the next :meth:`draw_case` in the same
        folder does not draw them again and waits for them. Does nothing without a child."""
        from . import case as figures
        if self._proc is None or self._ahead is not None or not stems:
            return
        job = {"result": dict(partial), "out_dir": str(Path(out_dir).resolve()), "formats": tuple(formats),
               "dpi": dpi or figures.DPI, "only": tuple(stems), "skip": ()}
        if self._send(job):
            self._ahead = {k: job[k] for k in ("out_dir", "formats", "dpi", "only")}

    def draw_case(self, result, out_dir, formats=("png",), dpi=None, meanwhile=None):
        """{title: [file names]} as :func:`compare.figures.case.draw_case` returns them; every file
        exists when this returns. ``meanwhile()``, if given, is called while the child draws
        (not when this process draws the figures itself)."""
        from . import case as figures
        dpi = dpi or figures.DPI
        reply = self._draw_in_child(result, out_dir, formats, dpi, meanwhile)
        if reply is not None:
            return reply
        self.fell_back += 1
        return figures.draw_case(result, out_dir, formats, dpi)

    def _send(self, job):
        try:
            _send(self._proc.stdin, job)
            return True
        except (OSError, pickle.PickleError):
            self.close()
            return False

    def _reply(self):
        try:
            reply = _receive(self._proc.stdout)
        except (OSError, EOFError, pickle.PickleError):
            return None
        return reply.get("figures")

    def _draw_in_child(self, result, out_dir, formats, dpi, meanwhile):
        """The child's {title: names} (with the figures sent ahead), or None (the child is then
        ended) if it is not there, its pipe broke or it failed."""
        ahead, self._ahead = self._ahead, None
        if self._proc is None:
            return None
        out = str(Path(out_dir).resolve())
        same = ahead is not None and (ahead["out_dir"], ahead["formats"], ahead["dpi"]) == (out, tuple(formats), dpi)
        skip = ahead["only"] if same else ()
        if not self._send({"result": dict(result), "out_dir": out, "formats": tuple(formats), "dpi": dpi,
                           "only": None, "skip": tuple(skip)}):
            return None
        if meanwhile is not None:
            meanwhile()
        drawn = {}
        if ahead is not None:  # the child answers in order: the figures sent ahead first
            part = self._reply()
            if part is None:
                self.close()
                return None
            if skip:  # else they went to another folder or format, and this job draws them all again
                drawn.update(part)
        part = self._reply()
        if part is None:
            self.close()
            return None
        drawn.update(part)
        from . import case as figures
        names = figures.figure_names(result, formats)
        if any(drawn.get(title) != files for title, files in names.items()):
            self.close()  # something drawn ahead is not this result's: draw it all here
            return None
        return names

    def close(self, kill=False):
        """End the child (it exits when its input closes; ``kill``: at once) and wait for it."""
        proc, self._proc = self._proc, None
        if proc is None:
            return
        if kill:
            proc.kill()
        for stream in (proc.stdin, proc.stdout):
            try:
                stream.close()
            except OSError:
                pass
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()

    def __enter__(self):
        return self

    def __exit__(self, kind, *exc):
        self.close(kill=kind is not None)  # interrupted: no figure is written after this returns
        return False

def _warm_up():
    """Draw one small sheet with text, a line and an image, so that the fonts, the Agg canvas
    and the first-use caches are loaded before the first real figure."""
    import numpy as np
    from matplotlib import rc_context

    from .base import AGG_RC, FONT, Sheet, agg_canvas
    sheet = Sheet(1.0, 1.0)
    ax = sheet.add(0.3, 0.3, 0.6, 0.6)
    ax.imshow(np.zeros((2, 2)), extent=(0, 1, 0, 1))
    ax.plot([0, 1], [0, 1], lw=1)
    ax.set_xlabel("x", fontsize=FONT)
    sheet.fig.text(0.1, 0.9, "J = 1.0", fontsize=FONT)
    sheet.fig.set_dpi(20)
    with rc_context(AGG_RC):
        agg_canvas(sheet.fig).draw()


def main():
    """The child: warm up, then draw each job sent on stdin -- {result, out_dir, formats, dpi,
    only, skip}, the last two as :func:`compare.figures.case.draw_case` takes them -- answering
    {"figures": {title: names}} or {"error": "error text"} on stdout; exit when stdin closes.
    Ctrl-C is the parent's to handle."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    chan_in = os.fdopen(os.dup(0), "rb")
    chan_out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # anything printed goes to stderr, not into the frames
    from . import case as figures
    _warm_up()
    while True:
        try:
            job = _receive(chan_in)
        except EOFError:
            return 0
        try:
            reply = {"figures": figures.draw_case(job["result"], job["out_dir"], job["formats"], job["dpi"],
                                                  job["only"], job["skip"])}
        except Exception as exc:  # noqa: BLE001 -- the parent draws them itself
            reply = {"error": f"{type(exc).__name__}: {exc}"}
        _send(chan_out, reply)


if __name__ == "__main__":
    sys.exit(main())
