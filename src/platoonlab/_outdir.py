"""Output directories (``--out``): who owns one, who may write it, and how it is replaced.

The rules (``docs/reliability.md``, "Output directories"):

* **Ownership.** A command that replaces its whole output (``simulate``, ``design``,
  ``sumo``, ``reproduce``) writes a run marker :data:`RUN_MARKER` last, naming the command,
  its version and every file it wrote. ``--out`` may be replaced only if it is absent,
  empty, or holds such a marker of the same command and nothing the marker does not list
  (:func:`check_replaceable`). A sweep's directory is owned through its ``manifest.json``
  (:mod:`platoonlab.sweep._run`).
* **Deletion.** Replacing an output deletes only the files its marker lists
  (:func:`remove_owned`): a file put there since is kept, with a warning.
* **Staging.** The new output is written in a fresh staging directory beside ``--out`` and
  swapped in whole (:meth:`OutputDir.staged`): ``--out`` is always the old complete output,
  absent for an instant, or the new complete output.
* **Locks.** A command holds a lock (:func:`output_lock`, ``fcntl.flock`` on
  ``.<name>.lock`` beside ``--out``) from its checks to its last write; a second command on
  the same directory is refused at once, naming the process that holds it. The kernel
  releases the lock when its process dies, ``kill -9`` included.
* **Symbolic links.** ``--out`` a link to a directory means that directory: the staging
  directory and the lock are beside the link's target, the link is left as it is.
* **Messages** name ``--out`` as the user gave it, never a staging directory.
"""

from __future__ import annotations

import contextlib
import errno
import json
import logging
import os
import secrets
import shutil
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any

from platoonlab._files import read_input_json
from platoonlab._io import write_json
from platoonlab.errors import PlatoonlabInputError, shorten

__all__ = ["IN_PLACE_RECORD", "RUN_MARKER", "InPlaceFiles", "OutputDir", "OutputDirError",
           "check_replaceable", "claim_output", "clean_siblings", "output_lock", "prepare_writes",
           "remove_owned"]

RUN_MARKER = ".platoonlab-run.json"
"""File in an output directory naming the command that wrote it, its version and its files
(``{"command": ..., "version": ..., "files": [relative paths], "sha256": {path: digest}}``),
written last. A listed file whose digest no longer matches was changed by the user since: it
is neither replaced nor deleted."""

log = logging.getLogger("platoonlab")


class OutputDirError(PlatoonlabInputError):
    """An output directory that a command may not write or replace."""


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


# --- ownership ----------------------------------------------------------------------------

IN_PLACE_RECORD = ".platoonlab-files.json"
"""File in a directory written in place (a sweep's ``--out``) recording the files a command
wrote there, each with its SHA-256 (``{"files": {name: sha256}}``)."""


def _sha256(path: Path) -> str | None:
    """The SHA-256 of a regular file (``None`` for a link, a directory or an unreadable file)."""
    import hashlib

    if path.is_symlink() or not path.is_file():
        return None
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


class InPlaceFiles:
    """The files a command writes into a directory it owns and writes in place (a sweep's
    figures and margin curve beside its parts), recorded in :data:`IN_PLACE_RECORD` with their
    SHA-256 as each is written.

    A rerun replaces or removes a file only if it is absent or the record holds it unchanged:
    a file of the same name that the user put there, or changed since, is left as it is, with
    a warning (nothing a command did not write is overwritten or deleted).

    Parameters
    ----------
    directory : Path
        The directory (it exists and is the command's own).
    """

    def __init__(self, directory: Path) -> None:
        self.directory = directory
        try:
            data = read_input_json(directory / IN_PLACE_RECORD, "a record of written files")
        except PlatoonlabInputError:
            data = None
        files = data.get("files") if isinstance(data, dict) else None
        self._files: dict[str, str] = (
            {k: v for k, v in files.items() if isinstance(k, str) and isinstance(v, str)}
            if isinstance(files, dict) else {})

    def _ours(self, name: str) -> bool:
        path = self.directory / name
        if not path.exists() and not path.is_symlink():
            return True
        return name in self._files and _sha256(path) == self._files[name]

    def writable(self, name: str) -> bool:
        """Whether ``name`` may be written (absent, or as this command wrote it); else a
        warning says it is left as it is."""
        if self._ours(name):
            return True
        log.warning("%s: not written by platoonlab here (or changed since): left as it is, "
                    "not replaced", self.directory / name)
        return False

    def remove(self, name: str) -> None:
        """Delete ``name`` if this command wrote it and it is unchanged (else keep it, with a
        warning if it exists)."""
        path = self.directory / name
        if (path.exists() or path.is_symlink()) and self.writable(name):
            path.unlink()
        if name in self._files and not path.exists():
            del self._files[name]
            self._save()

    def wrote(self, path: Path) -> None:
        """Record ``path`` (a file in the directory) as written by this command, now."""
        digest = _sha256(path)
        if digest is not None:
            self._files[path.name] = digest
            self._save()

    def _save(self) -> None:
        write_json(self.directory / IN_PLACE_RECORD, {"files": dict(sorted(self._files.items()))})


def prepare_writes(directory: Any, names: Iterable[str] | None, function: str,
                   argument: str = "out_dir") -> InPlaceFiles:
    """Check, before anything is written, that writing the files ``names`` into
    ``directory`` (a Python API's ``write(out_dir)``) replaces nothing platoonlab did not
    write there: ``directory`` is a directory, or absent with an existing parent (it is then
    created), and each name is absent or as platoonlab recorded it (:class:`InPlaceFiles`).
    ``names=None``: every entry the directory holds (a writer whose names are not known
    beforehand, :func:`~platoonlab.sumo.run_sumo`'s ``workdir``).

    Raises
    ------
    ArgumentError
        Naming ``function``, ``argument`` and the file or directory.
    """
    from platoonlab._args import require_path
    from platoonlab.errors import ArgumentError

    out = Path(require_path(directory, function, argument))
    if out.exists() and not out.is_dir():
        raise ArgumentError(function, argument, f"{out} exists and is not a directory")
    if not out.exists():
        if not out.parent.is_dir():
            raise ArgumentError(function, argument, f"{out}: its parent {out.parent} is not a "
                                                    "directory")
        out.mkdir()
    owned = InPlaceFiles(out)
    if names is None:
        names = [p.name for p in out.iterdir() if p.name != IN_PLACE_RECORD]
    for name in names:
        if not owned._ours(name):
            raise ArgumentError(function, argument, f"{out / name} exists and was not written "
                                                    "by platoonlab there (or was changed since): "
                                                    "it is not replaced; move it or write "
                                                    "elsewhere")
    return owned


def _listed(paths: Any) -> set[str] | None:
    """The files a marker lists, or ``None`` if the list is not one platoonlab writes
    (a path that is absolute, empty or climbs out with ``..`` voids the whole marker)."""
    if not isinstance(paths, list) or not all(isinstance(p, str) for p in paths):
        return None
    out = set()
    for text in paths:
        p = PurePosixPath(text)
        if not text or p.is_absolute() or ".." in p.parts or str(p) != text:
            return None
        out.add(text)
    return out


def _marker_data(directory: Path) -> dict[str, Any]:
    """``directory``'s run marker as read (empty if absent or not a JSON object)."""
    try:
        data = read_input_json(directory / RUN_MARKER, "a run marker")
    except PlatoonlabInputError:
        return {}
    return data if isinstance(data, dict) else {}


def read_marker(directory: Path) -> tuple[str | None, set[str] | None]:
    """The command and the listed files of ``directory``'s run marker (``None`` for what it
    does not say, or if it is damaged: not JSON, nested too deeply, another shape)."""
    data = _marker_data(directory)
    if not data:
        return None, None
    command = data.get("command")
    return (command if isinstance(command, str) else None), _listed(data.get("files"))


def changed_entries(directory: Path, limit: int | None = 4) -> list[str]:
    """Up to ``limit`` (``None``: all) files ``directory``'s run marker lists with a SHA-256
    that no longer matches (the user edited or replaced them since; markers without digests:
    none)."""
    data = _marker_data(directory)
    digests = data.get("sha256")
    listed = _listed(data.get("files")) or set()
    if not isinstance(digests, dict):
        return []
    out = []
    for rel, digest in sorted(digests.items()):
        if rel not in listed:
            continue
        path = directory / rel
        if (path.exists() or path.is_symlink()) and _sha256(path) != digest:
            out.append(rel)
            if limit is not None and len(out) >= limit:
                break
    return out


def _walk(root: Path) -> Iterator[tuple[str, bool]]:
    """Every entry under ``root`` as (relative POSIX path, is a real directory); links are
    entries, never followed."""
    for top, dirs, files in os.walk(root):
        rel = Path(top).relative_to(root)
        for name in dirs:
            path = Path(top) / name
            yield (rel / name).as_posix(), not path.is_symlink()
        for name in files:
            yield (rel / name).as_posix(), False


def foreign_entries(directory: Path, owned: set[str], limit: int = 4) -> list[str]:
    """Up to ``limit`` entries of ``directory`` that are neither the marker, a file in
    ``owned``, nor a directory on the way to one."""
    parents = {str(PurePosixPath(p).parent) for p in owned}
    ancestors = {a for p in parents for a in [p, *map(str, PurePosixPath(p).parents)]}
    out: list[str] = []
    for rel, is_dir in _walk(directory):
        if rel == RUN_MARKER or rel in owned or (is_dir and rel in ancestors):
            continue
        out.append(rel)
        if len(out) >= limit:
            break
    return out


def check_replaceable(target: Path, command: str, shown: str | None = None) -> None:
    """Refuse to replace ``target`` unless it is absent, empty, or an earlier output of
    ``command`` holding only the files its run marker lists.

    Parameters
    ----------
    target : Path
        The directory (a symbolic link already resolved).
    command : str
        The command that would replace it.
    shown : str, optional
        How to name it in messages (``--out`` as given; default ``target``).

    Raises
    ------
    OutputDirError
        Naming ``shown`` and what is in the way.
    """
    name = str(target) if shown is None else shown
    if not target.exists():
        return
    if not target.is_dir():
        raise OutputDirError(f"{name}: --out exists and is not a directory")
    if not any(target.iterdir()):
        return
    if not (target / RUN_MARKER).is_file():
        raise OutputDirError(
            f"{name}: --out holds {_listing(foreign_entries(target, set()))}, which platoonlab "
            f"{command} did not write (no {RUN_MARKER}); {command} replaces the whole "
            "directory, so give a new or empty one")
    owner, owned = read_marker(target)
    if owner != command:
        what = f"a 'platoonlab {shorten(owner)}' output" if owner else "a damaged run marker"
        raise OutputDirError(f"{name}: --out holds {what}, not a 'platoonlab {command}' one; "
                             "give another --out")
    if owned is None:
        raise OutputDirError(f"{name}: --out has a run marker without a valid list of its "
                             "files (an older platoonlab's, or damaged), so nothing in it is "
                             "known to be platoonlab's: delete it yourself or give another "
                             "--out")
    foreign = foreign_entries(target, owned)
    if foreign:
        raise OutputDirError(
            f"{name}: --out holds {_listing(foreign)}, which platoonlab {command} did not "
            f"write; {command} replaces only its own output: move it or give another --out")
    changed = changed_entries(target)
    if changed:
        raise OutputDirError(
            f"{name}: --out holds {_listing(changed)}, changed since platoonlab {command} "
            f"wrote it; {command} replaces only its own output unchanged: move it or give "
            "another --out")


def _listing(entries: list[str]) -> str:
    """Entries for a message: the first few, each cut short."""
    return ", ".join(shorten(e, 60) for e in entries[:3]) + (" …" if len(entries) > 3 else "")


def remove_owned(directory: Path) -> list[str]:
    """Delete the files ``directory``'s run marker lists, the marker, and the directories
    left empty; returns what is left (nothing: ``directory`` is gone too).

    Entries are found by walking ``directory`` without following links, so a listed name
    never reaches outside it.
    """
    _owner, owned = read_marker(directory)
    owned = (owned or set()) - set(changed_entries(directory, limit=None))
    for rel, is_dir in list(_walk(directory)):
        if not is_dir and (rel in owned or rel == RUN_MARKER):
            with contextlib.suppress(FileNotFoundError):
                (directory / rel).unlink()
    for top, _dirs, _files in os.walk(directory, topdown=False):
        with contextlib.suppress(OSError):
            os.rmdir(top)  # only if empty
    if not directory.exists():
        return []
    return [rel for rel, _ in _walk(directory)]


def clean_siblings(target: Path) -> None:
    """Remove what processes that no longer run left beside ``target``: their staging
    directories (``.<name>.staging-<pid>-<token>``, all theirs) and the old copies they had
    renamed aside (``.<name>.old-<pid>-<token>``: only the files its marker lists)."""
    import glob

    prefix = f".{target.name}."
    for stale in target.parent.glob(f"{glob.escape(prefix)}*-*-*"):  # "a*" matches no "abc"
        if not stale.name.startswith(prefix):
            continue
        kind, _, rest = stale.name[len(prefix):].partition("-")
        pid = rest.partition("-")[0]
        if not pid.isdigit() or _pid_alive(int(pid)) or stale.is_symlink():
            continue
        if kind == "staging":
            shutil.rmtree(stale, ignore_errors=True)
        elif kind == "old":
            remove_owned(stale)


# --- locks --------------------------------------------------------------------------------

_HELD: dict[Path, int] = {}
"""Locks this process holds (lock file → depth): a nested claim of the same directory (the
CLI around the sweep API) does not lock twice."""


def _lock_file(target: Path) -> Path:
    return target.parent / f".{target.name}.lock"


def _create_parents(directory: Path) -> list[Path]:
    """``mkdir -p directory``; returns the directories created (outermost first)."""
    missing = [d for d in [directory, *directory.parents] if not d.exists()]
    for d in reversed(missing):
        with contextlib.suppress(FileExistsError):
            d.mkdir()
    return list(reversed(missing))


def _holder(fd: int) -> str:
    """Who holds the lock, from the lock file's text (written by the holder)."""
    try:
        data = json.loads(os.pread(fd, 4096, 0).decode("utf-8", "replace") or "{}")
        return f"platoonlab {shorten(str(data['command']))} (pid {int(data['pid'])})"
    except (OSError, ValueError, KeyError, TypeError):
        return "another platoonlab process"


def _ours(fd: int) -> bool:
    """Whether the open file ``fd`` can be a lock file: a regular file, empty or holding the
    ``{"command": …, "pid": …}`` a platoonlab process writes (a user's file of that name, a
    symbolic link's target or a FIFO is not, and is never truncated or removed)."""
    import stat

    info = os.fstat(fd)
    if not stat.S_ISREG(info.st_mode):
        return False
    if info.st_size == 0:
        return True
    try:
        data = json.loads(os.pread(fd, 4096, 0).decode("utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and set(data) == {"command", "pid"}


def _acquire(lock: Path, command: str, shown: str) -> int:
    """Open and lock ``lock`` (non-blocking); refuse at once if another process holds it, or
    if ``lock`` is not a lock file platoonlab wrote (a symbolic link is never followed)."""
    import errno
    import fcntl

    flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NOFOLLOW", 0)
    while True:
        try:
            fd = os.open(lock, flags | os.O_NONBLOCK, 0o666)
        except OSError as exc:
            if exc.errno != errno.ELOOP:
                raise
            fd = -1
        if fd < 0 or not _ours(fd):
            if fd >= 0:
                os.close(fd)
            raise OutputDirError(f"{shown}: {lock} is in the way of --out's lock file (it is "
                                 "a symbolic link or a file platoonlab did not write: it is "
                                 "kept); move it away and run again")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            who = _holder(fd)
            os.close(fd)
            raise OutputDirError(f"{shown}: --out is in use by {who}; wait for it to end or "
                                 "give another --out") from None
        try:
            same = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:  # not a file its last holder removed while we waited to lock it
            os.ftruncate(fd, 0)
            os.pwrite(fd, json.dumps({"command": command, "pid": os.getpid()}).encode(), 0)
            return fd
        os.close(fd)


@contextlib.contextmanager
def output_lock(target: Path, command: str, shown: str | None = None) -> Iterator[None]:
    """Hold the lock of the output directory ``target`` for the block.

    Parameters
    ----------
    target : Path
        The output directory (need not exist; its parents are created, and removed again
        at the end if still empty).
    command : str
        Recorded in the lock file, for the message another process gives.
    shown : str, optional
        ``--out`` as given, for messages.

    Raises
    ------
    OutputDirError
        At once, if another process holds the lock (naming it), or the lock file cannot be
        created (naming ``shown``).
    """
    name = str(target) if shown is None else shown
    lock = _lock_file(Path(os.path.abspath(target)))
    if lock in _HELD:
        _HELD[lock] += 1
        try:
            yield
        finally:
            _HELD[lock] -= 1
        return
    created: list[Path] = []
    try:
        created = _create_parents(lock.parent)
        fd = _acquire(lock, command, name)
    except OSError as exc:
        for d in reversed(created):
            with contextlib.suppress(OSError):
                d.rmdir()
        where = exc.filename if isinstance(exc.filename, str) else str(lock.parent)
        raise OutputDirError(f"{name}: cannot write --out: {where}: "
                             f"{exc.strerror or exc} (its lock file {lock.name} and staging "
                             "directory go beside it)") from None
    _HELD[lock] = 1
    try:
        yield
    finally:
        del _HELD[lock]
        with contextlib.suppress(OSError):
            if os.stat(lock).st_ino == os.fstat(fd).st_ino:
                os.unlink(lock)  # while locked: a waiting process re-checks the inode
        os.close(fd)
        for d in reversed(created):
            with contextlib.suppress(OSError):
                d.rmdir()  # a failed start leaves no empty parents


# --- staging and swap ---------------------------------------------------------------------

def _files_of(stage: Path) -> list[str]:
    return sorted(rel for rel, is_dir in _walk(stage) if not is_dir)


@dataclass(frozen=True)
class OutputDir:
    """A claimed output directory (from :func:`claim_output`).

    Attributes
    ----------
    path : Path
        The directory written (a symbolic link given as ``--out`` resolved).
    shown : str
        ``--out`` as given (messages name it).
    command : str
        The command writing it.
    """

    path: Path
    shown: str
    command: str

    def sibling(self, kind: str) -> Path:
        """A directory beside :attr:`path` (same file system): ``.<name>.<kind>``."""
        return self.path.parent / f".{self.path.name}.{kind}"

    def visible(self, path: str | Path, stage: Path) -> str:
        """``path`` (in ``stage``) as the user will see it: under ``--out``."""
        p = Path(path)
        try:
            rel = p.relative_to(stage)
        except ValueError:
            return str(p)
        return self.shown if rel == Path(".") else str(Path(self.shown) / rel)

    def swap_in(self, stage: Path) -> None:
        """Mark ``stage`` as a complete output (the marker lists its files) and put it in
        :attr:`path`'s place; the earlier output is renamed aside and only its listed files
        are deleted.

        At every instant ``path`` is the old complete output, absent (between two renames)
        or the new complete output, never a mix.
        """
        from platoonlab._version import __version__

        files = _files_of(stage)
        write_json(stage / RUN_MARKER, {"command": self.command, "version": __version__,
                                        "files": files,
                                        "sha256": {rel: _sha256(stage / rel) for rel in files}})
        if not self.path.exists():
            os.rename(stage, self.path)
            return
        # not refused now (the new output is complete and would be lost): a file the user
        # put into --out since the claim is kept in the old copy, below
        from platoonlab._interrupts import deferred_interrupts

        old = self.sibling(f"old-{os.getpid()}-{secrets.token_hex(4)}")
        with deferred_interrupts() as check_interrupt:  # never cut between the two renames
            os.rename(self.path, old)
            os.rename(stage, self.path)
            check_interrupt()  # the new output is in place; the old copy is left to clean
        kept = remove_owned(old)
        if kept:
            log.warning("%s: kept %s (put there during the run, not written by platoonlab "
                        "%s) in %s", self.shown, _listing(kept), self.command, old)

    @contextlib.contextmanager
    def writing(self, stage: Path) -> Iterator[None]:
        """Raise an :class:`OSError` of the block (disk full, ``File too large``) again naming
        the file under ``--out`` rather than under the staging directory ``stage``."""
        try:
            yield
        except OSError as exc:
            if exc.filename is None:
                raise
            raise OSError(exc.errno or errno.EIO, exc.strerror or str(exc),
                          self.visible(exc.filename, stage)) from None

    @contextlib.contextmanager
    def staged(self) -> Iterator[Path]:
        """A fresh staging directory beside :attr:`path`, swapped in when the block ends.

        An exception (``KeyboardInterrupt`` included) removes it and leaves ``path`` as it
        was; a ``kill -9`` leaves ``.<name>.staging-<pid>-<token>``, which the next claim
        removes. Errors name files under ``--out`` (:meth:`writing`).
        """
        stage = self.sibling(f"staging-{os.getpid()}-{secrets.token_hex(4)}")
        try:
            with self.writing(stage):
                stage.mkdir()
                yield stage
                self.swap_in(stage)
        finally:
            if stage.exists():
                shutil.rmtree(stage, ignore_errors=True)


def resolve_out(out: str | Path) -> Path:
    """The directory ``--out`` names: absolute, with symbolic links followed.

    Raises
    ------
    OutputDirError
        For a symbolic link to nothing, or a path with no name of its own (``/``).
    """
    given = Path(out).expanduser()
    path = Path(os.path.realpath(given))
    if given.is_symlink() and not path.exists():
        raise OutputDirError(f"{out}: --out is a symbolic link to {shorten(str(path))}, "
                             "which does not exist: create it or give another --out")
    if not path.name:
        raise OutputDirError(f"{out}: --out must be a directory below the file-system root")
    return path


@contextlib.contextmanager
def claim_output(out: str | Path, command: str) -> Iterator[OutputDir]:
    """Check ``--out``, lock it and clean what killed runs left beside it, for the block.

    Everything that can refuse ``--out`` happens here, before any work: a command calls it
    first and writes through :meth:`OutputDir.staged` at the end.

    Parameters
    ----------
    out : str or Path
        ``--out`` as given.
    command : str
        The command (``"simulate"``).

    Yields
    ------
    OutputDir

    Raises
    ------
    OutputDirError
        ``--out`` is not a directory this command may replace (the current directory or one
        holding it included: replacing it would pull the directory the command runs in from
        under it), cannot be written, or is in use by another process.
    """
    shown = str(out)
    path = resolve_out(out)
    cwd = Path(os.path.realpath(Path.cwd()))
    if path == cwd or path in cwd.parents:
        raise OutputDirError(f"{shown}: --out is the current directory or holds it; "
                             f"{command} replaces its whole --out, so give a directory of its own")
    check_replaceable(path, command, shown)
    with output_lock(path, command, shown):
        check_replaceable(path, command, shown)  # it may have changed before the lock
        clean_siblings(path)
        yield OutputDir(path, shown, command)
