"""Output folders that bmh writes completely or not at all, and never at the cost of
files it did not write; JSON-safe copies of results.

Every writing command (``bmh run``, ``validate``, ``calibrate``, ``export``, ...) goes
through :func:`output_directory`; the rule is the same for all of them:

- one bmh process at a time writes a folder: it holds the folder lock (:class:`FolderLock`,
  the file :data:`LOCK_NAME`) from the check until the files are in place, and a second
  process is refused ("in use by another bmh process");
- a folder that does not exist, or is empty, is written;
- a folder that bmh wrote before (it holds the manifest :data:`MANIFEST`, listing the files
  bmh wrote there) is replaced: bmh's old files are removed, the new ones moved in;
- anything else (files bmh did not write, or a folder another bmh command wrote) is refused
  unless ``overwrite=True`` -- and even then only bmh's own files are removed or replaced;
  the other files stay where they are and are listed in :attr:`OutputDirectory.kept`. A file
  bmh did not write that has the name of one of the new files is never replaced (error).

The results are first written into a temporary folder (``.<name>.tmp-*`` next to a new
folder, ``.bmh-tmp-*`` inside an existing one, so ``--out .`` works); only when everything
is written are the files moved into place. Temporary folders that a killed run left behind
(recognised by their name *and* a manifest saying ``"status": "writing"`` from a process
that no longer runs) are removed the next time the same folder is written.
"""

from __future__ import annotations

import atexit
import contextlib
import json
import math
import os
import re
import shutil
import socket
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path, PurePosixPath
from types import TracebackType
from typing import Any

import numpy as np

from bmh.errors import InputError

#: name of the manifest bmh writes into every output folder (the files bmh wrote there)
MANIFEST = ".bmh-run.json"
_INNER_TMP = ".bmh-tmp-"
_INNER_OLD = ".bmh-old-"
_MAX_LISTED = 5


def _bmh_version() -> str:
    try:
        from importlib.metadata import version

        return version("bmh")
    except ImportError:  # PackageNotFoundError: not installed (run from a source tree)
        return "unknown"


def _read_manifest(folder: Path) -> dict[str, Any] | None:
    """The folder's manifest as a dict, or None when there is none or it is unusable."""
    p = folder / MANIFEST
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or not isinstance(doc.get("files", []), list):
        return None
    return doc


def _safe_relpath(s: Any) -> str | None:
    # a manifest entry names a file inside the folder; anything else is ignored (a damaged or
    # hand-made manifest must never make bmh delete a file outside the folder)
    if not isinstance(s, str) or not s or "\\" in s:
        return None
    p = PurePosixPath(s)
    if p.is_absolute() or any(part in ("", ".", "..") for part in p.parts):
        return None
    return p.as_posix()


def _pid_alive(pid: Any) -> bool:
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, another user's
        return True
    except OSError:
        return False
    return True


def _is_stale_tmp(folder: Path) -> bool:
    """A temporary folder of a bmh process that no longer runs (name checked by the caller)."""
    if not folder.is_dir() or folder.is_symlink():
        return False
    doc = _read_manifest(folder)
    if doc is None or doc.get("status") != "writing":
        return False
    if doc.get("host") != socket.gethostname():
        # another machine (shared disk): only after a day
        return time.time() - folder.stat().st_mtime > 86400
    return not _pid_alive(doc.get("pid"))


def _files_under(folder: Path, skip: Iterable[str] = ()) -> list[str]:
    """Relative POSIX paths of the files (and symlinks, and empty folders as 'name/')."""
    skip = set(skip)
    out: list[str] = []

    def walk(d: Path, rel: str) -> None:
        entries = sorted(os.scandir(d), key=lambda e: e.name)
        if not entries and rel:
            out.append(rel + "/")
        for e in entries:
            r = f"{rel}{e.name}" if not rel else f"{rel}/{e.name}"
            if not rel and e.name in skip:
                continue
            if e.is_dir(follow_symlinks=False):
                walk(Path(e.path), r)
            else:
                out.append(r)

    walk(folder, "")
    return out


# --------------------------------------------------------------------------- folder lock
#: name of the lock file every writing command keeps in its output folder while it runs
LOCK_NAME = ".bmh.lock"
#: locks this process holds: (pid, lock path) -> 1 (released at exit if still held)
_HELD: dict[tuple[int, str], int] = {}
#: folders created only to hold a lock, removed again if still empty when it is released
_CREATED: dict[tuple[int, str], Path] = {}


def _lock_pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    except (OverflowError, OSError):
        return False
    return True


class FolderLock:
    """An exclusive lock on an output folder: the file :data:`LOCK_NAME` in it, holding pid,
    host, start time and who holds it (``what``). One writer at a time: a second one is
    refused with the holder named ("in use by bmh run (pid ...): another bmh process ...").
    A lock left by a process that no longer runs on this host is taken over, with a
    message. Locks still held when the interpreter exits are released then (``atexit``),
    so an error between taking the lock and writing leaves none behind."""

    def __init__(self, folder: str | os.PathLike[str], *, what: str = "bmh",
                 notify: Callable[[str], None] | None = None, reentrant: bool = False) -> None:
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self.what = what
        self.notify = notify or (lambda msg: print(f"bmh: {msg}", file=sys.stderr))
        #: a lock this process already holds counts as taken (it stays the holder's): the
        #: output folder of a command guards against other processes; a journal (not
        #: reentrant) also against a second writer in the same process
        self.reentrant = reentrant
        self.held = False

    @property
    def _key(self) -> tuple[int, str]:
        return (os.getpid(), str(self.path.resolve()))

    def _info(self) -> dict[str, Any]:
        return {"pid": os.getpid(), "host": socket.gethostname(), "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                "what": self.what}

    def acquire(self) -> FolderLock:
        if self.held:
            return self
        key = self._key
        if not self.folder.exists():
            self.folder.mkdir(parents=True, exist_ok=True)
            _CREATED[key] = self.folder
        try:
            self._take()
        except _HeldHere:  # this process holds it already: nothing to take or release
            return self
        except BaseException:
            self._remove_created(key)
            raise
        _HELD[key] = 1
        self.held = True
        return self

    def _take(self) -> None:
        for _ in range(3):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                holder = self._read()
                pid, host = holder.get("pid"), holder.get("host")
                if self.reentrant and host == socket.gethostname() and pid == os.getpid():
                    raise _HeldHere from None
                if host == socket.gethostname() and isinstance(pid, int) and not _lock_pid_alive(pid):
                    self.notify(f"taking over the lock of {str(self.folder)!r} left by process {pid} on {host} "
                                f"(started {holder.get('started', '?')}), which is no longer running")
                    with contextlib.suppress(FileNotFoundError):
                        self.path.unlink()
                    continue
                if not holder:  # being written by another process right now, or empty
                    time.sleep(0.2)
                    holder = self._read()
                    if not holder:
                        raise InputError(f"output folder {str(self.folder)!r}: lock file {str(self.path)!r} is "
                                         "unreadable; if no bmh run uses this folder, remove it") from None
                    continue
                raise InputError(
                    f"output folder {str(self.folder)!r} is in use by {holder.get('what', 'bmh')} "
                    f"(pid {pid} on {host}, since {holder.get('started', '?')}): another bmh process is "
                    "writing it; wait for it to finish, stop it or choose another folder"
                    + ("" if host == socket.gethostname() else
                       f" -- if that run is gone, remove {str(self.path)!r}")
                ) from None
            with os.fdopen(fd, "w") as fh:
                fh.write(json.dumps(self._info()) + "\n")
            return
        raise InputError(f"output folder {str(self.folder)!r}: could not take its lock {str(self.path)!r}")

    def _read(self) -> dict[str, Any]:
        try:
            d = json.loads(self.path.read_text(encoding="utf-8") or "{}")
        except (OSError, json.JSONDecodeError, UnicodeDecodeError):
            return {}
        return d if isinstance(d, dict) else {}

    def _remove_created(self, key: tuple[int, str]) -> None:
        folder = _CREATED.pop(key, None)
        if folder is not None:
            with contextlib.suppress(OSError):
                folder.rmdir()  # only if still empty: nothing but the lock was ever in it

    def release(self) -> None:
        if not self.held:
            return
        self.held = False
        key = self._key
        _HELD.pop(key, None)
        if self._read().get("pid") == os.getpid():
            with contextlib.suppress(FileNotFoundError):
                self.path.unlink()
        self._remove_created(key)

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


class _HeldHere(Exception):
    """The lock file is this process's own (a reentrant :class:`FolderLock`)."""


@atexit.register
def _release_all() -> None:
    """Locks of this process still held at exit (an error after the lock was taken)."""
    pid = os.getpid()
    for key in [k for k in _HELD if k[0] == pid]:
        _HELD.pop(key, None)
        lock = Path(key[1])
        with contextlib.suppress(OSError, ValueError):
            if json.loads(lock.read_text(encoding="utf-8") or "{}").get("pid") == pid:
                lock.unlink()
        folder = _CREATED.pop(key, None)
        if folder is not None:
            with contextlib.suppress(OSError):
                folder.rmdir()


def _listing(names: list[str]) -> str:
    shown = ", ".join(names[:_MAX_LISTED])
    return shown + (f" and {len(names) - _MAX_LISTED} more" if len(names) > _MAX_LISTED else "")


class OutputDirectory:
    """An output folder being written; see the module docstring for the rule.

    Create it with :func:`output_directory` (which checks the folder at once, before any
    long computation), then write the results into the temporary folder that ``with``
    yields. On a clean exit the files are moved into place; on an exception nothing in the
    output folder changes.

    Attributes (after the ``with`` block)
    ----------
    path : Path
        The output folder as given.
    files : list of str
        Files written (relative POSIX paths), as listed in the manifest.
    removed : list of str
        bmh's own old files that the new results did not replace (now deleted).
    kept : list of str
        Files bmh did not write, left in place (only with ``overwrite``).
    cleaned : list of str
        Temporary folders of killed bmh runs that were removed.
    """

    def __init__(self, path: str | os.PathLike[str], *, overwrite: bool = False, kind: str = "run",
                 preserve: Iterable[str] = (), need_bytes: int = 0, lock: bool = True) -> None:
        self.path = Path(path)
        self.target = self.path.resolve()
        self.overwrite = overwrite
        self.kind = kind
        self.preserve = {MANIFEST, LOCK_NAME, *preserve}
        self.need_bytes = int(need_bytes)
        self.files: list[str] = []
        self.removed: list[str] = []
        self.kept: list[str] = []
        self.cleaned: list[str] = []
        self._tmp: Path | None = None
        self.lock: FolderLock | None = None
        self.check()
        if lock:  # held from now (before the long computation) until the files are in place
            self.lock = FolderLock(self.target, what=f"bmh {kind}", reentrant=True).acquire()

    def close(self) -> None:
        """Release the folder lock (done by the ``with`` block; call it when the results
        will not be written, e.g. the computation failed). Idempotent."""
        if self.lock is not None:
            self.lock.release()
            self.lock = None

    def __del__(self) -> None:  # an OutputDirectory dropped unwritten (its caller failed)
        with contextlib.suppress(Exception):
            self.close()

    # ------------------------------------------------------------------ checks
    @property
    def _label(self) -> str:
        return repr(str(self.path))

    def _clean_stale(self) -> None:
        parent = self.target.parent
        pat = re.compile(r"^\." + re.escape(self.target.name) + r"\.(tmp|old)-")
        places = []
        if parent.is_dir():
            places += [e for e in parent.iterdir() if pat.match(e.name)]
        if self.target.is_dir():
            places += [e for e in self.target.iterdir() if e.name.startswith((_INNER_TMP, _INNER_OLD))]
        for e in places:
            if _is_stale_tmp(e):
                shutil.rmtree(e, ignore_errors=True)
                self.cleaned.append(str(e))

    def _state(self) -> tuple[dict[str, Any] | None, list[str], list[str]]:
        """(manifest, bmh's own files, other files) of the existing output folder."""
        t = self.target
        skip = set(self.preserve)
        for e in t.iterdir():
            if e.name.startswith((_INNER_TMP, _INNER_OLD)) and _read_manifest(e) is not None:
                skip.add(e.name)  # a temporary folder of a bmh run still writing
            elif e.name.startswith(MANIFEST + ".tmp-") and e.is_file():
                skip.add(e.name)  # a manifest being replaced
        files = _files_under(t, skip)
        doc = _read_manifest(t)
        listed = set()
        if doc is not None and doc.get("status") == "complete":
            listed = {r for r in map(_safe_relpath, doc.get("files", [])) if r}
        owned = [f for f in files if f.rstrip("/") in listed or f in listed]
        foreign = [f for f in files if f not in owned]
        return doc, owned, foreign

    def _foreign_error(self, foreign: list[str]) -> InputError:
        n = len(foreign)
        return InputError(
            f"output folder {self._label} holds {n} {'file' if n == 1 else 'files'} bmh did not "
            f"write ({_listing(foreign)}); expected a new or empty folder or one bmh wrote -- "
            "pass --overwrite to write into it anyway (bmh then replaces only its own files and "
            "keeps the others)")

    def check(self) -> None:
        """Refuse now what the write would refuse later: a file in the way, files bmh did
        not write (without ``overwrite``), no write permission, too little disk space."""
        t = self.target
        if t.exists() and not t.is_dir():
            raise InputError(f"output folder {self._label} exists and is a file; expected a folder "
                             "(or a name that does not exist yet)")
        self._clean_stale()
        if t.is_dir():
            doc, owned, foreign = self._state()
            if doc is not None and owned and doc.get("kind") not in (None, self.kind) and not self.overwrite:
                raise InputError(
                    f"output folder {self._label} holds the results of `bmh {doc.get('kind')}`; expected "
                    f"a new folder for `bmh {self.kind}` -- choose another folder or pass --overwrite")
            if foreign and not self.overwrite:
                raise self._foreign_error(foreign)
            where = t
        else:
            where = t.parent
            while not where.exists():
                where = where.parent
            if not where.is_dir():
                raise InputError(f"output folder {self._label}: {str(where)!r} is a file; expected a folder")
        if not os.access(where, os.W_OK | os.X_OK):
            raise InputError(f"output folder {self._label}: no permission to write in {str(where)!r}; "
                             "expected a folder you can write to")
        if self.need_bytes > 0:
            free = shutil.disk_usage(where).free
            if free < self.need_bytes:
                raise InputError(
                    f"output folder {self._label}: {free / 1e6:.0f} MB free on its disk, the results "
                    f"need about {self.need_bytes / 1e6:.0f} MB; free some space, choose another "
                    "folder or a shorter --duration")

    # ------------------------------------------------------------------ writing
    def _marker(self, folder: Path) -> None:
        doc = {"status": "writing", "kind": self.kind, "pid": os.getpid(),
               "host": socket.gethostname(), "started_utc": _utc_now()}
        (folder / MANIFEST).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")

    def __enter__(self) -> Path:
        t = self.target
        if t.is_dir():
            tmp = Path(tempfile.mkdtemp(prefix=_INNER_TMP, dir=t))
        else:
            t.parent.mkdir(parents=True, exist_ok=True)
            tmp = Path(tempfile.mkdtemp(prefix=f".{t.name}.tmp-", dir=t.parent))
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes 0700; a result folder is ordinary
        self._marker(tmp)
        self._tmp = tmp
        return tmp

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        tmp = self._tmp
        assert tmp is not None
        self._tmp = None
        try:
            if exc_type is not None:  # the exception goes on (None: not swallowed)
                shutil.rmtree(tmp, ignore_errors=True)
                return
            try:
                self._commit(tmp)
            except BaseException:
                shutil.rmtree(tmp, ignore_errors=True)
                raise
        finally:
            self.close()

    def _commit(self, tmp: Path) -> None:
        t = self.target
        new = _files_under(tmp, skip={MANIFEST})
        doc = {"bmh": _bmh_version(), "kind": self.kind, "status": "complete",
               "written_utc": _utc_now(), "files": new}
        (tmp / MANIFEST).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
        if not t.exists():
            try:
                os.rename(tmp, t)
            except OSError:
                if not t.is_dir():
                    raise
            else:
                self.files = new
                return
        _, owned, foreign = self._state()
        foreign = [f for f in foreign if not (tmp.parent == t and f.split("/")[0] == tmp.name)]
        if foreign and not self.overwrite:
            raise self._foreign_error(foreign)
        newset = {f.rstrip("/") for f in new}
        clash = [f for f in foreign
                 if f.rstrip("/") in newset
                 or any(n.startswith(f.rstrip("/") + "/") or f.startswith(n + "/") for n in newset)]
        if clash:
            raise InputError(
                f"output folder {self._label}: {_listing(clash)} (not written by bmh) would be "
                "replaced by a file of the same name; expected them moved away first (bmh does "
                "not replace files it did not write)")
        old = Path(tempfile.mkdtemp(prefix=_INNER_OLD, dir=t))
        self._marker(old)
        moved_old: list[str] = []
        moved_new: list[str] = []
        # while files move, the manifest claims the old and the new ones: a kill in between
        # leaves no file of bmh's that a later run would take for the user's
        man = t / MANIFEST
        old_manifest = man.read_bytes() if man.is_file() else None
        claim = dict(doc, files=sorted(set(owned) | set(new)))
        try:
            _write_atomic(man, json.dumps(claim, indent=1) + "\n")
            for f in owned:
                if f.endswith("/"):
                    continue
                dst = old / f
                dst.parent.mkdir(parents=True, exist_ok=True)
                os.replace(t / f, dst)
                moved_old.append(f)
            for f in new:
                if f.endswith("/"):
                    (t / f).mkdir(parents=True, exist_ok=True)
                    continue
                dst = t / f
                dst.parent.mkdir(parents=True, exist_ok=True)
                os.replace(tmp / f, dst)
                moved_new.append(f)
            os.replace(tmp / MANIFEST, t / MANIFEST)
        except BaseException:
            for f in reversed(moved_new):
                with contextlib.suppress(OSError):
                    os.replace(t / f, tmp / f)
            for f in reversed(moved_old):
                with contextlib.suppress(OSError):
                    (t / f).parent.mkdir(parents=True, exist_ok=True)
                    os.replace(old / f, t / f)
            with contextlib.suppress(OSError):
                if old_manifest is None:
                    man.unlink(missing_ok=True)
                else:
                    _write_atomic(man, old_manifest.decode("utf-8", "replace"))
            shutil.rmtree(old, ignore_errors=True)
            raise
        shutil.rmtree(old, ignore_errors=True)
        shutil.rmtree(tmp, ignore_errors=True)
        # folders that only held bmh's old files and are empty now
        for f in sorted(owned, key=lambda s: -s.count("/")):
            d = (t / f.rstrip("/")) if f.endswith("/") else (t / f).parent
            while d != t and t in d.parents:
                try:
                    d.rmdir()
                except OSError:
                    break
                d = d.parent
        self.files = new
        self.removed = [f for f in owned if f.rstrip("/") not in newset]
        self.kept = foreign

    def notes(self) -> list[str]:
        """One line per thing the user should know (files kept, stale folders removed)."""
        out = []
        if self.kept:
            out.append(f"kept {len(self.kept)} {'file' if len(self.kept) == 1 else 'files'} bmh did "
                       f"not write in {self.path}: {_listing(self.kept)}")
        if self.cleaned:
            out.append(f"removed {len(self.cleaned)} temporary {'folder' if len(self.cleaned) == 1 else 'folders'} "
                       f"of an interrupted bmh run: {_listing([Path(c).name for c in self.cleaned])}")
        return out


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + f".tmp-{os.getpid()}")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def _utc_now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def output_directory(path: str | os.PathLike[str], *, overwrite: bool = False, kind: str = "run",
                     preserve: Iterable[str] = (), need_bytes: int = 0, lock: bool = True) -> OutputDirectory:
    """Check the output folder ``path`` now and return the context manager that writes it.

    Usage::

        od = output_directory(out, overwrite=False, kind="run", need_bytes=30e6)
        ...  # the long computation
        with od as tmp:           # tmp: an empty temporary folder
            (tmp / "summary.json").write_text(...)
        print(od.notes())         # files kept, stale temporary folders removed

    Parameters
    ----------
    path : path
        The output folder (may be ``.`` or the current directory).
    overwrite : bool
        Write into a folder that holds files bmh did not write (they are kept and listed in
        ``kept``) or that another bmh command wrote.
    kind : str
        The command writing (``"run"``, ``"validate"``, ``"calibrate"``, ``"export"``, ...);
        recorded in the manifest.
    preserve : iterable of str
        Top-level names in the folder that the caller manages itself (e.g. a journal or a
        lock file): neither removed nor counted as foreign.
    need_bytes : int
        Expected size of the results; less free disk space is refused now.
    lock : bool
        Take the folder lock (:class:`FolderLock`, the one ``bmh study`` takes) now and keep
        it until the ``with`` block ends (or :meth:`OutputDirectory.close`): a second bmh
        process writing the same folder meanwhile is refused ("in use by another bmh
        process"). A folder that does not exist yet is created to hold the lock (and
        removed again if nothing is written).

    Raises
    ------
    InputError
        ``path`` is a file, holds files bmh did not write (without ``overwrite``), is not
        writable, or its disk has less than ``need_bytes`` free -- and, when the results are
        moved into place, a file bmh did not write has the name of a new file.
    """
    return OutputDirectory(path, overwrite=overwrite, kind=kind, preserve=preserve, need_bytes=need_bytes,
                           lock=lock)


@contextlib.contextmanager
def atomic_directory(out_dir: str | Path, *, overwrite: bool = False, kind: str = "output") -> Iterator[Path]:
    """Deprecated spelling of ``with output_directory(out_dir) as tmp`` (same rule)."""
    with output_directory(out_dir, overwrite=overwrite, kind=kind) as tmp:
        yield tmp


def json_safe(o: Any) -> Any:
    """JSON-safe copy of nested results: NumPy scalars and arrays to Python, non-finite
    floats to None (JSON has no NaN), paths to strings, mapping keys to strings."""
    if isinstance(o, Mapping):
        return {str(k): json_safe(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [json_safe(v) for v in o]
    if isinstance(o, np.ndarray):
        return json_safe(o.tolist())
    if isinstance(o, np.generic):
        o = o.item()
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if isinstance(o, Path):
        return str(o)
    return o


def round_floats(o: Any, digits: int = 7) -> Any:
    """JSON-safe copy (:func:`json_safe`) with every float rounded to ``digits``
    significant digits (for files people read: 9.300000029219905 -> 9.3)."""
    o = json_safe(o)
    if isinstance(o, dict):
        return {k: round_floats(v, digits) for k, v in o.items()}
    if isinstance(o, list):
        return [round_floats(v, digits) for v in o]
    if isinstance(o, float) and o != 0.0:
        return float(f"{o:.{digits}g}")
    return o
