"""Run journals shared by ``bmh study`` and ``bmh calibrate``: JSON lines, one writer.

A journal is a text file: the first line is a header (what the runs belong to: the study
or calibration settings), every further line one finished run. Each batch of lines is
flushed and fsynced, so a crash or Ctrl-C loses at most the runs in flight, and the same
command resumes by replaying the journal and computing only what is missing.

- **One writer per output folder**: opening a journal takes the folder lock
  (:class:`bmh.fsutil.FolderLock`, ``.bmh.lock``: pid, host, start time) -- the same lock
  every writing command takes. A second run on the same folder is refused with the
  holder's pid and host; a lock left by a dead process on this host is taken over, with a
  message saying so.
- **A cut last line** (the process was killed while writing it) is truncated before
  anything is appended, so the next record never lands on a broken line.
- **A header mismatch** (the folder holds the journal of another study) is one clear
  error; nothing is overwritten.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, TextIO

from bmh.errors import InputError
from bmh.fsutil import LOCK_NAME, FolderLock, json_safe

# the folder lock lives in bmh.fsutil (every writing command takes it); re-exported here
__all__ = ["LOCK_NAME", "FolderLock", "Journal"]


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
