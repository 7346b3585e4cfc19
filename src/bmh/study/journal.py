"""Run journals shared by ``bmh study`` and ``bmh calibrate``: JSON lines, one writer.

A journal is a text file: the first line is a header (what the runs belong to: the study
or calibration settings), every further line one finished run. Each batch of lines is
flushed and fsynced, so a crash or Ctrl-C loses at most the runs in flight, and the same
command resumes by replaying the journal and computing only what is missing.

- **One writer per output folder**: opening a journal takes a lock file in its folder
  (``.bmh.lock``: pid, host, start time). A second run on the same folder is refused with
  the holder's pid and host; a lock left by a dead process on this host is taken over,
  with a message saying so.
- **A cut last line** (the process was killed while writing it) is truncated before
  anything is appended, so the next record never lands on a broken line.
- **A header mismatch** (the folder holds the journal of another study) is one clear
  error; nothing is overwritten.
"""

from __future__ import annotations

import json
import os
import socket
import sys
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, TextIO

from bmh.errors import InputError
from bmh.fsutil import json_safe

LOCK_NAME = ".bmh.lock"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


class FolderLock:
    """An exclusive lock on an output folder (a lock file holding pid and host)."""

    def __init__(self, folder: str | Path, *, what: str = "bmh", notify: Callable[[str], None] | None = None) -> None:
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self.what = what
        self.notify = notify or (lambda msg: print(f"bmh: {msg}", file=sys.stderr))
        self.held = False

    def _info(self) -> dict[str, Any]:
        return {"pid": os.getpid(), "host": socket.gethostname(), "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                "what": self.what}

    def acquire(self) -> FolderLock:
        self.folder.mkdir(parents=True, exist_ok=True)
        for _ in range(3):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                holder = self._read()
                pid, host = holder.get("pid"), holder.get("host")
                if host == socket.gethostname() and isinstance(pid, int) and not _pid_alive(pid):
                    self.notify(f"taking over the lock of {str(self.folder)!r} left by process {pid} on {host} "
                                f"(started {holder.get('started', '?')}), which is no longer running")
                    with _suppress_missing():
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
                    f"(pid {pid} on {host}, since {holder.get('started', '?')}); wait for it to finish or stop it"
                    + ("" if host == socket.gethostname() else
                       f" -- if that run is gone, remove {str(self.path)!r}")
                ) from None
            with os.fdopen(fd, "w") as fh:
                fh.write(json.dumps(self._info()) + "\n")
            self.held = True
            return self
        raise InputError(f"output folder {str(self.folder)!r}: could not take its lock {str(self.path)!r}")

    def _read(self) -> dict[str, Any]:
        try:
            d = json.loads(self.path.read_text(encoding="utf-8") or "{}")
        except (OSError, json.JSONDecodeError, UnicodeDecodeError):
            return {}
        return d if isinstance(d, dict) else {}

    def release(self) -> None:
        if self.held:
            if self._read().get("pid") == os.getpid():
                with _suppress_missing():
                    self.path.unlink()
            self.held = False

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


class _suppress_missing:
    def __enter__(self) -> None:
        return None

    def __exit__(self, typ, val, tb) -> bool:
        return typ is not None and issubclass(typ, FileNotFoundError)


def _canonical(obj: Any) -> Any:
    return json.loads(json.dumps(obj, sort_keys=True))


class Journal:
    """An append-only JSONL journal of finished runs, with its folder lock.

    Use as a context manager::

        with Journal(folder / "journal.jsonl", header, kind="bmh-study") as j:
            done = j.records          # replayed runs (list of dicts)
            j.append([rec, ...])      # flushed + fsynced

    Parameters
    ----------
    path : path
        The journal file; its folder gets the lock.
    header : mapping
        What the runs belong to; compared with an existing journal's first line.
    kind : str
        The journal's kind (``"bmh-study"``, ``"bmh-calibration"``), stored in the header.
    what : str
        Who holds the lock, for the message of a second run ("bmh study", ...).
    """

    def __init__(self, path: str | Path, header: Mapping[str, Any], *, kind: str, what: str = "bmh",
                 notify: Callable[[str], None] | None = None) -> None:
        self.path = Path(path)
        self.header = _canonical({"journal": kind, **dict(header)})
        self.kind = kind
        self.lock = FolderLock(self.path.parent, what=what, notify=notify)
        self.records: list[dict[str, Any]] = []
        self.repaired = 0  # bytes of a cut last line removed
        self._fh: TextIO | None = None

    def open(self) -> Journal:
        self.lock.acquire()
        try:
            self._load()
            self._fh = self.path.open("a", encoding="utf-8")
            if self.path.stat().st_size == 0:
                self._fh.write(json.dumps(self.header, sort_keys=True) + "\n")
                self._sync()
        except BaseException:
            self.lock.release()
            raise
        return self

    def _load(self) -> None:
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        if not data:
            return
        # a cut last line (no newline, or not JSON): truncate it before appending
        end = len(data)
        if not data.endswith(b"\n"):
            end = data.rfind(b"\n") + 1
        lines = data[:end].split(b"\n")[:-1] if end else []
        if lines:
            try:
                json.loads(lines[-1])
            except (json.JSONDecodeError, UnicodeDecodeError):
                end -= len(lines[-1]) + 1
                lines = lines[:-1]
        if not lines:
            if end == 0 and data:
                # not even a header line survived
                if data.lstrip()[:1] not in (b"{",):
                    raise InputError(f"journal {str(self.path)!r}: not a bmh journal (first line is not a header)")
            self._truncate(end, len(data))
            return
        try:
            head = json.loads(lines[0])
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise InputError(f"journal {str(self.path)!r}: not a bmh journal (first line is not a header)") from None
        if not isinstance(head, dict) or head.get("journal") != self.kind:
            raise InputError(f"journal {str(self.path)!r}: not a {self.kind} journal (its header says "
                             f"{head.get('journal') if isinstance(head, dict) else head!r})")
        if _canonical(head) != self.header:
            diff = sorted(k for k in set(head) | set(self.header) if head.get(k) != self.header.get(k))
            raise InputError(
                f"journal {str(self.path)!r}: written for another {self.kind.removeprefix('bmh-')} "
                f"(differs in: {', '.join(diff)}); use another output folder, or remove the folder to start over"
            )
        for i, ln in enumerate(lines[1:], start=2):
            try:
                rec = json.loads(ln)
            except (json.JSONDecodeError, UnicodeDecodeError):
                raise InputError(f"journal {str(self.path)!r}: line {i} is damaged (not JSON); "
                                 "only a cut last line can be repaired") from None
            self.records.append(rec)
        self._truncate(end, len(data))

    def _truncate(self, end: int, size: int) -> None:
        if end < size:
            with self.path.open("r+b") as fh:
                fh.truncate(end)
                fh.flush()
                os.fsync(fh.fileno())
            self.repaired = size - end

    def _sync(self) -> None:
        assert self._fh is not None
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def append(self, records: Iterable[Mapping[str, Any]]) -> None:
        """Append finished runs (one line each), flushed and fsynced."""
        if self._fh is None:
            raise RuntimeError("journal not open")
        n = 0
        for rec in records:
            self._fh.write(json.dumps(json_safe(rec), sort_keys=True, allow_nan=False) + "\n")
            n += 1
        if n:
            self._sync()

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None
        self.lock.release()

    def __enter__(self) -> Journal:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()
