"""Output folders: the rules every command that writes files follows, in one place.

A command only ever creates, replaces or deletes files it wrote itself.

* **Refused outright** as an output folder: the current folder ``.``, any folder above it,
  the user's home and the filesystem root ``/`` (such a folder holds far more than one
  command's output), and a path that exists but is not a folder.
* **Exclusive folders** (:attr:`FolderRules.exclusive`; a run folder is one run): a
  folder holding files is refused unless ``overwrite``. ``overwrite`` replaces the files
  of a previous sphcourse run, recognised by its manifest (e.g. ``summary.json`` or
  ``run.json``) or by the lock a killed run left; a folder holding any file the command
  does not write is refused with the names of those files, and a folder without a
  manifest is refused as not a previous run's. Nothing in a refused folder is touched.
* **Shared folders** (figures, SWIFT files, Planet files, student notebooks): the
  command writes its own file names only and leaves every other file alone.
* **One command per folder**: a lock file beside the folder (``.NAME.sphcourse-lock`` in
  its parent) holds the pid of the process using it, under an advisory ``flock`` that
  dies with the process; a second command on the folder is refused at start with the
  first's pid, and the lock of a killed run is taken over by the next.
* **Checked before the work**: the folder is created (with the user's umask, as
  ``mkdir`` creates folders), a test file is written in it and removed, and its free
  space is compared with an estimate of what the command will write; a read-only
  folder, a file in its place or too little space is an :class:`OutputFolderError`
  before anything runs.
* **Moved in file by file**: results are written into a scratch folder inside the
  output folder (``.sphcourse-tmp.PID.XXXXXXXX``) and moved into place one file at a
  time with atomic renames, after the folder has been checked again; a file added to
  the folder meanwhile is kept (a new name is linked in, never renamed over a file that
  appeared during the run).
* **Nothing left behind**: scratch folders are removed on every exit path (errors,
  Ctrl-C, SIGTERM, SIGHUP); what a killed process leaves (scratch folders, test files,
  the rules' own leftovers such as a checkpoint's ``.checkpoint_*.tmp``, and the hidden
  ``.NAME.xxxxxxxx`` folders earlier versions wrote beside the folder) is recognised
  and removed by the next command on that folder.

Use :class:`OutputFolder` as a context manager::

    with OutputFolder("out", RULES, overwrite=False, need_bytes=10**6) as folder:
        scratch = folder.scratch()
        (scratch / "result.txt").write_text("42")
        folder.commit(scratch)

Imports: only the standard library.
"""
from __future__ import annotations

import contextlib
import errno
import os
import re
import secrets
import shutil
import signal
import sys
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

try:                                   # POSIX; without it the lock falls back to the pid check
    import fcntl
except ImportError:                    # pragma: no cover - Windows
    fcntl = None

__all__ = ["OutputFolderError", "OutputFolderExists", "OutputFolderBusy", "NotEnoughSpace",
           "FolderRules", "OutputFolder", "refused_location", "find_debris", "probe_writable",
           "check_free_space", "lock_path", "format_bytes", "LOCK_SUFFIX", "SCRATCH_PREFIX",
           "PROBE_PREFIX", "Terminated"]

#: the lock file beside a folder NAME is ``.NAME`` + this
LOCK_SUFFIX = ".sphcourse-lock"
#: scratch folders inside an output folder start with this
SCRATCH_PREFIX = ".sphcourse-tmp."
#: the writability test file inside an output folder starts with this
PROBE_PREFIX = ".sphcourse-probe."
#: signals that end a command with its scratch folders removed (SIGINT raises KeyboardInterrupt)
_SIGNALS = tuple(s for s in (getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None)) if s)


class OutputFolderError(ValueError):
    """An output folder the rules refuse, or one that cannot be written (the message says why)."""


class OutputFolderExists(OutputFolderError, FileExistsError):
    """The output path is a file, or the folder holds files the command may not replace."""


class OutputFolderBusy(OutputFolderError):
    """Another process holds the folder's lock; ``pid`` is its process id (None if unreadable)."""

    def __init__(self, message: str, pid: int | None):
        super().__init__(message)
        self.pid = pid


class NotEnoughSpace(OutputFolderError):
    """The filesystem has less free space than the command will write (``need``, ``free``: bytes)."""

    def __init__(self, message: str, need: int, free: int):
        super().__init__(message)
        self.need, self.free = need, free


def _never(path: Path) -> bool:
    return False


def _no_debris(folder: Path) -> list[Path]:
    return []


@dataclass(frozen=True)
class FolderRules:
    """What one command's output folder may hold.

    Parameters
    ----------
    what : str
        What the folder holds, for messages (``"run"``, ``"figure set"``).
    own : callable
        ``own(path)``: whether the entry ``path`` (directly inside the folder) is one the
        command writes.
    is_manifest : callable
        ``is_manifest(path)``: whether ``path`` marks the folder as a previous output of
        the command (exclusive folders).
    manifests : tuple of str
        The manifest names, for messages.
    exclusive : bool
        The folder is one output (a run): foreign files are refused, ``overwrite``
        replaces the previous output's files. Otherwise the folder is shared.
    empty_unless_overwrite : bool
        A shared folder that holds files is refused without ``overwrite``.
    extra_debris : callable
        ``extra_debris(folder)``: the command's own leftovers of a killed process inside
        the folder (e.g. a checkpoint's temporary file).
    hint : str
        How the caller allows replacing files (``"pass --overwrite"``).
    """

    what: str
    own: Callable[[Path], bool]
    is_manifest: Callable[[Path], bool] = _never
    manifests: tuple = ()
    exclusive: bool = False
    empty_unless_overwrite: bool = True
    extra_debris: Callable[[Path], list] = _no_debris
    hint: str = "pass --overwrite"


# --------------------------------------------------------------------------- small helpers
def format_bytes(n: float) -> str:
    """``n`` bytes in words with its unit, e.g. ``'12.3 MB (12345678 bytes)'``."""
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if abs(n) >= size:
            return f"{n / size:.3g} {unit} ({int(n)} bytes)"
    return f"{int(n)} bytes"


def _names(paths: Iterable[Path], limit: int = 10) -> str:
    """``a.txt, data/ and 3 more``: the names of ``paths``, folders with a slash."""
    names = sorted(p.name + ("/" if p.is_dir() and not p.is_symlink() else "") for p in paths)
    shown = ", ".join(names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")


def _why(exc: OSError) -> str:
    """An OSError in one line: its text and its errno name (``Permission denied (EACCES)``)."""
    name = errno.errorcode.get(exc.errno or 0, "")
    return f"{exc.strerror or exc}" + (f" ({name})" if name else "")


def _remove(path: Path) -> bool:
    """Remove a file or a folder tree; False if it could not be removed."""
    try:
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink()
    except FileNotFoundError:
        return True
    except OSError:
        return False
    return True


# --------------------------------------------------------------------------- the checks
def refused_location(path: str | os.PathLike) -> str | None:
    """Why ``path`` may never be an output folder, or None.

    Refused: the current folder, any folder above it, the user's home and the root.
    """
    target = Path(os.path.abspath(path))
    try:
        target = target.resolve()
        cwd = Path.cwd().resolve()
    except (OSError, RuntimeError):
        return None
    if target == Path(target.anchor):
        return "the root of the filesystem"
    try:
        if target == Path.home().resolve():
            return "your home folder"
    except (KeyError, RuntimeError, OSError):
        pass
    if target == cwd:
        return "the current folder"
    if cwd.is_relative_to(target):
        return "a folder above the current folder"
    return None


def lock_path(folder: str | os.PathLike) -> Path:
    """The lock file of ``folder``: ``.NAME.sphcourse-lock`` beside it (in its parent)."""
    real = Path(os.path.abspath(folder)).resolve()
    return real.parent / f".{real.name}{LOCK_SUFFIX}"


def find_debris(folder: str | os.PathLike, rules: FolderRules | None = None) -> list[Path]:
    """What killed commands left in and beside ``folder``: removable once its lock is held.

    Inside: scratch folders (``.sphcourse-tmp.*``), test files (``.sphcourse-probe.*``)
    and the rules' own leftovers. Beside it: the hidden ``.NAME.xxxxxxxx`` folders earlier
    versions wrote results into, when everything in them is a file the rules own.
    """
    folder = Path(folder)
    found = []
    if folder.is_dir():
        for p in folder.iterdir():
            if (p.name.startswith(SCRATCH_PREFIX) and p.is_dir() and not p.is_symlink()) or \
                    (p.name.startswith(PROBE_PREFIX) and not p.is_dir()):
                found.append(p)
        if rules is not None:
            found += rules.extra_debris(folder)
    legacy = re.compile(re.escape(f".{folder.name}.") + r"[a-z0-9_]{8}")
    parent = Path(os.path.abspath(folder)).parent
    if rules is not None and parent.is_dir():
        for p in parent.iterdir():
            if legacy.fullmatch(p.name) and p.is_dir() and not p.is_symlink() and \
                    all(rules.own(c) for c in p.iterdir()):
                found.append(p)
    return sorted(found)


def probe_writable(folder: str | os.PathLike) -> None:
    """Write a test file into ``folder`` and remove it; an OutputFolderError if that fails."""
    folder = Path(folder)
    probe = folder / f"{PROBE_PREFIX}{os.getpid()}.{secrets.token_hex(4)}"
    try:
        with open(probe, "xb") as fh:
            fh.write(b"sphcourse: can this folder be written?\n")
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as exc:
        raise OutputFolderError(f"cannot write into output folder {folder}: {_why(exc)}; choose a folder "
                                "you can write to") from None
    finally:
        with contextlib.suppress(OSError):
            probe.unlink(missing_ok=True)


def check_free_space(folder: str | os.PathLike, need: int, what: str = "the results") -> int:
    """Refuse (:class:`NotEnoughSpace`) when ``folder``'s filesystem has less than ``need`` bytes free.

    Returns the free space in bytes. ``what`` describes the ``need`` for the message.
    """
    free = int(shutil.disk_usage(folder).free)
    if need > free:
        raise NotEnoughSpace(f"not enough free space for output folder {folder}: {what} need about "
                             f"{format_bytes(need)}, the filesystem has {format_bytes(free)} free; free "
                             "some space or choose another folder", int(need), free)
    return free


def _content_problem(folder: Path, rules: FolderRules, overwrite: bool, stale: bool) -> list[Path]:
    """The files a previous output left that may be replaced; an OutputFolderExists if refused."""
    entries = sorted(folder.iterdir())
    if not entries:
        return []
    own = [p for p in entries if rules.own(p)]
    if not rules.exclusive:
        if rules.empty_unless_overwrite and not overwrite:
            raise OutputFolderExists(f"output folder {folder} already holds files ({_names(entries)}); "
                                     f"choose another or {rules.hint}")
        return own
    foreign = [p for p in entries if not rules.own(p)]
    if foreign:
        flag = rules.hint.removeprefix("pass ")
        raise OutputFolderExists(
            f"output folder {folder} already holds files that are not a sphcourse {rules.what}'s: "
            f"{_names(foreign)}; they are kept: choose a new or empty folder ({flag} replaces only the "
            f"files of a previous {rules.what})")
    if not stale and not any(rules.is_manifest(p) for p in entries):
        raise OutputFolderExists(
            f"output folder {folder} holds {_names(entries)} but no {' or '.join(rules.manifests)}: "
            f"not the folder of a previous sphcourse {rules.what}; they are kept: choose a new or "
            "empty folder")
    if not overwrite:
        raise OutputFolderExists(f"output folder {folder} already holds files of a previous {rules.what} "
                                 f"({_names(entries)}); choose another or {rules.hint} to replace them")
    return own


# --------------------------------------------------------------------------- the lock
def _read_pid(fd: int) -> int | None:
    try:
        text = os.pread(fd, 64, 0).decode("ascii", "replace").split()
        return int(text[0]) if text else None
    except (OSError, ValueError):
        return None


def _alive(pid: int | None) -> bool:
    if not pid or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:            # exists, but not ours
        return True
    return True


class _Lock:
    """An exclusive lock on a folder: a file holding the pid, under ``flock``."""

    def __init__(self, path: Path, folder: Path):
        self.path, self.folder, self.fd = path, folder, None

    def _busy(self, pid):
        return OutputFolderBusy(f"output folder {self.folder} is in use by another sphcourse process "
                                f"(pid {pid if pid else 'unknown'}; lock file {self.path}); wait for it to "
                                "finish or choose another folder", pid)

    def acquire(self) -> int | None:
        """Take the lock; returns the pid of a killed process whose lock was taken over, or None."""
        for _ in range(20):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            except OSError as exc:
                raise OutputFolderError(f"cannot create the lock file {self.path} of output folder "
                                        f"{self.folder}: {_why(exc)}") from None
            old = _read_pid(fd)
            if not self._lock_fd(fd, old):
                os.close(fd)
                raise self._busy(old)
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if not same:                  # removed by the process that held it: try again
                os.close(fd)
                continue
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            self.fd = fd
            return old if old and old != os.getpid() else None
        raise OutputFolderError(f"could not take the lock {self.path} of output folder {self.folder}")

    @staticmethod
    def _lock_fd(fd, old):
        """Lock the file with flock (False if another process holds it); the pid check where flock fails."""
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                return True
            except BlockingIOError:
                return False
            except OSError:               # a filesystem without flock
                pass
        return not (_alive(old) and old != os.getpid())

    def held(self) -> bool:
        """Whether the lock file is still the one this process locked."""
        try:
            return self.fd is not None and os.stat(self.path).st_ino == os.fstat(self.fd).st_ino
        except OSError:
            return False

    def release(self, keep_pid: int | None = None):
        """Unlock and remove the lock file; with ``keep_pid``, leave it holding that (dead) pid."""
        if self.fd is None:
            return
        try:
            if keep_pid is not None:
                os.ftruncate(self.fd, 0)
                os.pwrite(self.fd, f"{keep_pid}\n".encode(), 0)
            elif self.held():
                os.unlink(self.path)
        except OSError:
            pass
        finally:
            os.close(self.fd)
            self.fd = None


class Terminated(SystemExit):
    """Raised by the signal handler of an open :class:`OutputFolder` (exit code 128 + signal)."""


def _terminate(signum, frame):
    print(f"terminated by signal {signum}: removing the scratch files", file=sys.stderr)
    raise Terminated(128 + signum)


# --------------------------------------------------------------------------- the folder
class OutputFolder:
    """An output folder opened under the rules (see the module docstring); a context manager.

    Parameters
    ----------
    path : path
        The output folder (created with its parents if needed).
    rules : FolderRules
        What the command writes there.
    overwrite : bool
        Allow replacing a previous output (exclusive folders) or files of the command's
        own names (shared folders).
    resume : bool
        Continue an output already in the folder: its files are kept and may be
        replaced, other files are left alone.
    need_bytes : int, optional
        What the command will write, for the free-space check (None: no check).
    need_what : str
        Describes ``need_bytes`` in the refusal.

    Attributes
    ----------
    path : Path
    removed_debris : list of Path
        Leftovers of killed commands that were removed on opening.
    replaced : list of Path
        Files of a previous output removed on opening (exclusive folders, ``overwrite``).
    stale_pid : int or None
        The pid of a killed process whose lock was taken over.
    written : set of str
        Names this command has moved into the folder.
    notes : list of str
        Things the caller should tell the user (e.g. results kept aside after a clash).
    """

    def __init__(self, path: str | os.PathLike, rules: FolderRules, *, overwrite: bool = False,
                 resume: bool = False, need_bytes: int | None = None, need_what: str = "the results"):
        self.path, self.rules = Path(path), rules
        self.overwrite, self.resume = bool(overwrite), bool(resume)
        self.need_bytes, self.need_what = need_bytes, need_what
        self.removed_debris, self.replaced, self.notes = [], [], []
        self.written: set[str] = set()
        self.stale_pid = None
        self._created: list[Path] = []
        self._scratch: list[Path] = []
        self._replaceable: set[str] = set()
        self._lock = None
        self._old_handlers = {}

    def __enter__(self) -> OutputFolder:
        self.open()
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        self.close(failed=exc_type is not None)
        return False

    def _mkdirs(self, path: Path) -> None:
        """Create ``path`` and its missing parents, remembering which were created."""
        missing = []
        p = Path(os.path.abspath(path))
        while not p.exists() and not p.is_symlink() and p != p.parent:
            missing.append(p)
            p = p.parent
        for p in reversed(missing):
            try:
                p.mkdir()
            except FileExistsError:
                continue
            except OSError as exc:
                raise OutputFolderError(f"cannot create output folder {self.path}: {_why(exc)} "
                                        f"({p})") from None
            self._created.append(p)

    def open(self) -> OutputFolder:
        """Check and prepare the folder (see the module docstring); returns self."""
        why = refused_location(self.path)
        if why is not None:
            raise OutputFolderError(f"refusing {str(self.path)!r} as an output folder: it is {why}, which "
                                    "holds more than this command's files; name a new or dedicated "
                                    "folder (e.g. results/)")
        if (self.path.exists() or self.path.is_symlink()) and not self.path.is_dir():
            raise OutputFolderExists(f"{self.path} exists and is not a folder; choose a folder name")
        try:
            self._mkdirs(Path(os.path.abspath(self.path)).parent)
            self._lock = _Lock(lock_path(self.path), self.path)
            self.stale_pid = self._lock.acquire()
            self._prepare()
        except BaseException:
            self.close(failed=True)
            raise
        return self

    def _prepare(self):
        self._mkdirs(self.path)
        stale = self.stale_pid is not None
        for p in find_debris(self.path, self.rules):
            if _remove(p):
                self.removed_debris.append(p)
                stale = True
        if self.resume:
            previous = [p for p in sorted(self.path.iterdir()) if self.rules.own(p)]
        else:
            previous = _content_problem(self.path, self.rules, self.overwrite, stale)
        probe_writable(self.path)
        if self.need_bytes is not None:
            check_free_space(self.path, self.need_bytes, self.need_what)
        if self.rules.exclusive and previous and not self.resume:
            for p in previous:
                if not _remove(p):
                    raise OutputFolderError(f"cannot remove {p} of the previous {self.rules.what}")
                self.replaced.append(p)
        else:
            self._replaceable.update(p.name for p in previous if self.overwrite or self.resume)
        self._install_signals()

    def _install_signals(self):
        if threading.current_thread() is not threading.main_thread():
            return
        for sig in _SIGNALS:
            with contextlib.suppress(ValueError, OSError):
                self._old_handlers[sig] = signal.signal(sig, _terminate)

    def close(self, failed: bool = False) -> None:
        """Remove the scratch folders, release the lock, restore the signal handlers.

        After a failure, folders this object created are removed again where still empty.
        """
        for p in self._scratch:
            shutil.rmtree(p, ignore_errors=True)
        self._scratch.clear()
        if failed:
            for p in reversed(self._created):
                try:
                    p.rmdir()
                except OSError:
                    break
            self._created.clear()
        if self._lock is not None:
            # a killed run's folder that this command did not clear keeps the killed run's lock:
            # it tells the next command that the files there are a sphcourse run's
            keep = failed and self.stale_pid is not None and self.path.is_dir() and \
                any(self.path.iterdir())
            self._lock.release(keep_pid=self.stale_pid if keep else None)
            self._lock = None
        for sig, old in self._old_handlers.items():
            with contextlib.suppress(ValueError, OSError, TypeError):
                signal.signal(sig, old)
        self._old_handlers.clear()

    def recheck(self) -> None:
        """Check the folder again before moving files in: still a folder, still locked by us."""
        if not self.path.is_dir():
            if self.path.exists() or self.path.is_symlink():
                raise OutputFolderError(f"output folder {self.path} was replaced by a file during the run; "
                                        "nothing more is written")
            self._mkdirs(self.path)
            self.notes.append(f"output folder {self.path} was removed during the run; created it again")
        if self._lock is None or not self._lock.held():
            raise OutputFolderError(f"the lock file {lock_path(self.path)} of output folder {self.path} was "
                                    "removed or replaced during the run: another process may be writing "
                                    "there; nothing more is written")

    def scratch(self) -> Path:
        """A new empty scratch folder inside the output folder (removed on :meth:`close`)."""
        self.recheck()
        while True:
            p = self.path / f"{SCRATCH_PREFIX}{os.getpid()}.{secrets.token_hex(4)}"
            try:
                os.mkdir(p)
            except FileExistsError:
                continue
            except OSError as exc:
                raise OutputFolderError(f"cannot write into output folder {self.path}: {_why(exc)}") from None
            self._scratch.append(p)
            return p

    def _move(self, src: Path, name: str) -> bool:
        """Move ``src`` to ``name`` in the folder; False (nothing moved) if a foreign file holds the name."""
        dest = self.path / name
        if name in self._replaceable or name in self.written:
            os.replace(src, dest)
            return True
        try:
            os.link(src, dest)              # never over a file that appeared during the run
        except FileExistsError:
            return False
        except OSError:                     # a filesystem without hard links
            if dest.exists() or dest.is_symlink():
                return False
            os.replace(src, dest)
            return True
        os.unlink(src)
        return True

    def commit(self, scratch: Path, last: tuple = ()) -> list[Path]:
        """Move every file of ``scratch`` into the folder, one atomic rename each, ``last`` last.

        A name held by a file that is not this command's (one added during the run) is
        kept; this command's file of that name stays in a visible folder
        ``sphcourse-results.PID.XXXX`` inside the output folder, and :attr:`notes` says so.

        Returns
        -------
        list of Path
            The files moved in.
        """
        self.recheck()
        names = sorted(p.name for p in scratch.iterdir())
        order = [n for n in names if n not in last] + [n for n in last if n in names]
        moved, clashes = [], []
        try:
            for name in order:
                if self._move(scratch / name, name):
                    self.written.add(name)
                    moved.append(self.path / name)
                else:
                    clashes.append(name)
        except OSError as exc:
            raise OutputFolderError(f"cannot move the results into output folder {self.path}: "
                                    f"{_why(exc)}") from None
        self._scratch.remove(scratch)
        if clashes:
            kept = self.path / f"sphcourse-results.{os.getpid()}.{secrets.token_hex(2)}"
            scratch.rename(kept)
            self.notes.append(f"{', '.join(clashes)} appeared in {self.path} during the run and "
                              f"{'are' if len(clashes) > 1 else 'is'} kept; this run's file(s) of that "
                              f"name are in {kept}")
        else:
            scratch.rmdir()
        return moved

    def write_text(self, name: str, text: str) -> Path:
        """Write one small text file into the folder atomically (through a scratch folder)."""
        scratch = self.scratch()
        (scratch / name).write_text(text, encoding="utf-8")
        self.commit(scratch)
        return self.path / name
