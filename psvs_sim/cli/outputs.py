"""All-or-nothing outputs of a command, checked before any work, and clean interrupts.

A command declares each file or folder it writes (:meth:`Outputs.file`,
:meth:`Outputs.folder`) at the start of its ``run``; each declaration is checked at once (a
folder that is an existing file, a file that is an existing folder, two outputs on one
path, a parent that is a file or cannot be written: :class:`~psvs_sim.errors.InvalidInputError`
naming the option) and returns where to write instead: a hidden staging folder
(``.psvs-sim-<command>-*.tmp``) in the output's nearest existing folder, so on the same file
system. When ``run`` returns, :func:`psvs_sim.cli.main` commits: every staged file is moved
into place with ``os.replace`` while SIGINT and SIGTERM are held off, so the set lands
whole. An error, Ctrl-C or SIGTERM before that removes the staging folders instead: an
output set is there entirely or not at all, and no temporary file stays behind.

SIGTERM is turned into the exception :class:`Terminated` (SIGINT already raises
``KeyboardInterrupt``) so that the same clean-up runs; ``main`` then prints one line and
exits 130 (SIGINT) or 143 (SIGTERM), the shell's codes for those signals.
"""

from __future__ import annotations

import os
import shutil
import signal
import tempfile
from pathlib import Path

from psvs_sim.errors import InvalidInputError
from psvs_sim.fileio import default_mode

_HELD = {signal.SIGINT, signal.SIGTERM}


class Terminated(BaseException):
    """SIGTERM arrived (a BaseException like KeyboardInterrupt: no ``except Exception`` swallows it)."""


def _raise_terminated(signum, frame):
    raise Terminated()


def raise_on_sigterm() -> None:
    """Make SIGTERM raise :class:`Terminated` in the main thread (elsewhere a no-op)."""
    try:
        signal.signal(signal.SIGTERM, _raise_terminated)
    except ValueError:  # not the main thread: signals are the host program's business
        pass


def _existing_ancestor(path: Path, option: str) -> Path:
    """The nearest existing folder above ``path``; a file on the way is an error."""
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise InvalidInputError(f"{option} {path}: {parent} is a file, not a folder")
            if not os.access(parent, os.W_OK | os.X_OK):
                raise InvalidInputError(f"{option} {path}: cannot write into {parent} (permission denied)")
            return parent
    raise InvalidInputError(f"{option} {path}: no existing folder above it")


class Outputs:
    """The outputs of one run of ``command`` (see the module docstring)."""

    def __init__(self, command: str):
        self.command = command
        self._entries: list[tuple[str, Path, Path, str]] = []  # (option, final, staged, kind)
        self._names: dict[Path, tuple[str, ...] | None] = {}  # folder -> the names it writes (None: any)
        self._stages: dict[Path, Path] = {}  # folder of the outputs -> its staging folder

    def _stage(self, option: str, final: Path) -> Path:
        """The staging folder of outputs beside ``final`` (one per folder: files a command
        puts beside each other, like a path file and its figure, stay beside each other)."""
        if final.parent in self._stages:
            return self._stages[final.parent]
        anchor = _existing_ancestor(final, option)
        try:
            stage = Path(tempfile.mkdtemp(prefix=f".psvs-sim-{self.command}-", suffix=".tmp", dir=anchor))
        except OSError as exc:
            raise InvalidInputError(f"{option} {final}: cannot write into {anchor} ({exc.strerror})") from None
        self._stages[final.parent] = stage
        return stage

    def _collides(self, option: str, final: Path) -> None:
        for other_option, other, _, kind in self._entries:
            names = self._names.get(other)
            inside = kind == "folder" and other in final.parents and (
                names is None or final.relative_to(other).parts[0] in names)
            if other == final or inside or final in other.parents:
                what = "the same path" if other == final else "one inside the other"
                raise InvalidInputError(f"{option} {final} and {other_option} {other} are {what}: "
                                        "one output would overwrite the other")

    def file(self, option: str, path) -> Path:
        """Declare the output file ``path`` (given by ``option``); returns where to write it."""
        final = Path(os.path.abspath(path))
        if final.is_dir():
            raise InvalidInputError(f"{option} {path}: is a folder; give a file name")
        if not final.name:
            raise InvalidInputError(f"{option} {path!r}: not a file name")
        self._collides(option, final)
        staged = self._stage(option, final) / final.name
        self._entries.append((option, final, staged, "file"))
        return staged

    def folder(self, option: str, path, names: tuple[str, ...] | None = None) -> Path:
        """Declare the output folder ``path`` (created if missing); returns where to write into.

        ``names``: the files (or sub-folders) the command writes there, when known: other
        outputs may then go into the folder under other names."""
        final = Path(os.path.abspath(path))
        if final.exists() and not final.is_dir():
            raise InvalidInputError(f"{option} {path}: is a file, not a folder")
        if final.parent == final:
            raise InvalidInputError(f"{option} {path}: the file system's root cannot be an output folder")
        self._collides(option, final)
        staged = self._stage(option, final) / final.name
        staged.mkdir()
        self._entries.append((option, final, staged, "folder"))
        self._names[final] = None if names is None else tuple(names)
        return staged

    def final(self, staged) -> Path:
        """The path where a file written at ``staged`` ends up."""
        staged = Path(staged)
        for _, final, where, kind in self._entries:
            if staged == where:
                return final
            if kind == "folder" and where in staged.parents:
                return final / staged.relative_to(where)
        raise KeyError(f"{staged} is not under any declared output")

    def commit(self) -> None:
        """Move everything staged into place (signals held off meanwhile), then clean up."""
        previous = signal.pthread_sigmask(signal.SIG_BLOCK, _HELD)
        try:
            for _, final, staged, kind in self._entries:
                if not staged.exists():
                    continue  # declared but not written (e.g. the run chose not to)
                final.parent.mkdir(parents=True, exist_ok=True)
                if kind == "file":
                    os.replace(staged, final)
                elif not final.exists():
                    os.chmod(staged, default_mode(0o777))
                    os.replace(staged, final)
                else:
                    for src in sorted(staged.rglob("*")):
                        dst = final / src.relative_to(staged)
                        if src.is_dir():
                            dst.mkdir(exist_ok=True)
                        else:
                            os.replace(src, dst)
        finally:
            self.discard()
            signal.pthread_sigmask(signal.SIG_SETMASK, previous)

    def discard(self) -> None:
        """Remove every staging folder (and whatever was written into it)."""
        for stage in self._stages.values():
            shutil.rmtree(stage, ignore_errors=True)
        self._stages.clear()
