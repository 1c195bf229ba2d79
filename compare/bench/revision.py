"""Another revision of tfcheck, to bench against (``tfcheck bench --against REV``): a temporary
``git worktree`` of REV, whose commands run in separate processes with the same interpreter and
that worktree first on ``PYTHONPATH`` (so ``python -m compare.cli`` there is REV's command line,
whatever is installed), beside this tfcheck's own commands, with the same measurement.

Compiled libraries (the kernels) are cached by their source's content (:mod:`ocp.cbuild`), so a
revision with other C sources builds its own once; each bench runs every command once untimed
first, on both sides alike."""
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from ocp.errors import CaseError

SOURCE_ROOT = Path(__file__).resolve().parents[2]  # the tree this tfcheck is imported from


def _git(*args, cwd=SOURCE_ROOT, check=True):
    return subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, check=check)


def check_revision(rev):
    """The commit ``rev`` names in the git repository this tfcheck runs from (CaseError naming
    ``--against`` if there is none, or tfcheck is not run from a git checkout)."""
    if shutil.which("git") is None:
        raise CaseError("--against", "needs git on PATH")
    top = _git("rev-parse", "--show-toplevel", check=False)
    if top.returncode != 0 or Path(top.stdout.strip()).resolve() != SOURCE_ROOT:
        raise CaseError("--against", f"needs tfcheck run from a git checkout (it runs from {SOURCE_ROOT})")
    r = _git("rev-parse", "--verify", "--quiet", f"{rev}^{{commit}}", check=False)
    if r.returncode != 0 or not r.stdout.strip():
        raise CaseError("--against", f"{rev!r} names no commit of {SOURCE_ROOT}")
    return r.stdout.strip()


class Revision:
    """``with Revision(rev) as other:`` a detached worktree of ``rev`` in a temporary folder,
    removed at the end. ``other.command(args)`` and ``other.env`` run a ``tfcheck`` command of
    that revision; :data:`THIS` is this tfcheck's own."""

    def __init__(self, rev):
        self.rev = rev
        self.commit = check_revision(rev)
        self.label = f"{rev} ({self.commit[:10]})"
        self.tmp = self.tree = None

    def __enter__(self):
        self.tmp = tempfile.mkdtemp(prefix="tfcheck-against-")
        self.tree = Path(self.tmp) / "tree"
        _git("worktree", "add", "--detach", "--quiet", str(self.tree), self.commit)
        return self

    def __exit__(self, *exc):
        _git("worktree", "remove", "--force", str(self.tree), check=False)
        _git("worktree", "prune", check=False)
        shutil.rmtree(self.tmp, ignore_errors=True)
        return False

    @property
    def env(self):
        return dict(os.environ, PYTHONPATH=os.pathsep.join([str(self.tree)] + _pythonpath()))

    def command(self, args):
        return [sys.executable, "-m", "compare.cli", *args]


class _This:
    """This tfcheck's commands, as :class:`Revision`'s."""
    label = "this tfcheck"
    commit = None

    @property
    def env(self):
        env = dict(os.environ)
        if _pythonpath():
            env["PYTHONPATH"] = os.pathsep.join(_pythonpath())
        return env

    def command(self, args):
        return [sys.executable, "-m", "compare.cli", *args]


def _pythonpath():
    return [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]


THIS = _This()
