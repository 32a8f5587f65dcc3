"""The server's journal: one JSON line per accepted batch, with a sequence number and a
checksum, appended and fsync'd before the batch is acknowledged.

A line is ``{"seq": n, "id": ..., "version": v, "changed": [...], "batch": {...},
"crc": "xxxxxxxx"}`` where ``crc`` is the CRC-32 of the line's bytes before ``,"crc"``.
On opening, a torn last line (no newline: the server died while writing it, so it was
never acknowledged) is cut off, so the next batch starts on a clean line. A changed,
deleted or undecodable line anywhere else is reported with the file and line number;
``recover=True`` starts from the last good line instead (the rest is kept in a
``.corrupt`` file next to the journal, and the cut is logged).
"""

from __future__ import annotations

import json
import logging
import os
import time
import warnings
import zlib
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Any

from ..errors import KineverseError

__all__ = ["Journal", "JournalError", "Record"]

log = logging.getLogger("kineverse.network")

_CRC = b',"crc":"'
_SUFFIX = len(_CRC) + 8 + 2  # ,"crc":"xxxxxxxx"}


class JournalError(KineverseError):
    """The journal is corrupt or cannot be written; names the file and line."""


@dataclass(frozen=True)
class Record:
    """One accepted batch as journalled."""

    seq: int
    id: str | None
    version: int
    changed: list[str]
    batch: dict[str, Any]


def encode_line(record: Record) -> bytes:
    body = json.dumps(
        {
            "seq": record.seq,
            "id": record.id,
            "version": record.version,
            "changed": record.changed,
            "batch": record.batch,
        },
        separators=(",", ":"),
        allow_nan=False,
    ).encode()[:-1]
    return body + b'%s%08x"}\n' % (_CRC, zlib.crc32(body))


def decode_line(line: bytes, seq: int) -> Record:
    """The record of one line (without its newline); ValueError says what is wrong."""
    if len(line) < _SUFFIX or line[-_SUFFIX:-10] != _CRC or line[-2:] != b'"}':
        raise ValueError("no checksum")
    body = line[:-_SUFFIX]
    if b"%08x" % zlib.crc32(body) != line[-10:-2]:
        raise ValueError("checksum mismatch (the line was changed)")
    doc = json.loads(body + b"}")
    if doc.get("seq") != seq:
        raise ValueError(f"sequence number {doc.get('seq')!r}, expected {seq} (a line is missing)")
    return Record(seq, doc["id"], int(doc["version"]), list(doc["changed"]), doc["batch"])


class Journal:
    """An append-only, checksummed journal file (created if missing).

    Raises:
        JournalError: a line other than a torn last one is corrupt (and not ``recover``).
    """

    def __init__(self, path: str | os.PathLike[str], *, recover: bool = False) -> None:
        self.path = FilePath(path)
        self.records: list[Record] = []  # what the file held on opening (see take())
        self.legacy = False  # a protocol-1 journal (no checksums), rewritten on opening
        raw = self.path.read_bytes() if self.path.exists() else b""
        good = self._read(raw, recover)
        self._file = self.path.open("ab")
        if good < len(raw):
            self._file.truncate(good)
            self._file.seek(good)
            self._sync()
        self._size = good
        self._count = len(self.records)

    def take(self) -> list[Record]:
        """The records read on opening (once: the journal does not keep them)."""
        records, self.records = self.records, []
        return records

    def _read(self, raw: bytes, recover: bool) -> int:
        """Parse ``raw`` into :attr:`records`; the number of good bytes."""
        lines = raw.split(b"\n")
        tail = lines.pop()  # after the last newline: b"" or a torn line
        if tail:
            # torn: the server died while writing it (before fsync and reply), so it was
            # never acknowledged; cut it off so the next line starts clean
            warnings.warn(
                f"journal {self.path}: cutting off a torn last line ({len(tail)} bytes)",
                RuntimeWarning,
                stacklevel=4,
            )
            log.warning("journal %s: cut off a torn last line of %d bytes", self.path, len(tail))
        if lines and _is_legacy(lines[0]):
            return self._read_legacy(lines)
        offset = 0
        for number, line in enumerate(lines, start=1):
            try:
                self.records.append(decode_line(line, len(self.records) + 1))
            except (ValueError, KeyError, TypeError) as exc:  # incl. UnicodeDecodeError
                where = f"journal {self.path} line {number}"
                if not recover:
                    raise JournalError(
                        f"{where} is corrupt: {exc}; restore the file, or start with "
                        "recover=True (`kineverse serve --recover`) to keep the "
                        f"{len(self.records)} good lines before it"
                    ) from None
                kept = self.path.with_name(f"{self.path.name}.corrupt-{int(time.time())}")
                kept.write_bytes(raw[offset:])
                log.warning(
                    "%s is corrupt (%s): starting from the %d good lines before it; the "
                    "rest is kept in %s",
                    where,
                    exc,
                    len(self.records),
                    kept,
                )
                return offset
            offset += len(line) + 1
        return offset

    def _read_legacy(self, lines: list[bytes]) -> int:
        """A journal of protocol 1 (bare change requests): read, to be rewritten."""
        for number, line in enumerate(lines, start=1):
            if not line.strip():
                continue
            try:
                batch = json.loads(line)
            except ValueError as exc:
                raise JournalError(f"journal {self.path} line {number}: {exc}") from None
            seq = len(self.records) + 1
            self.records.append(Record(seq, None, seq, [], batch))
        self.legacy = True
        return sum(len(line) + 1 for line in lines)

    def upgrade(self, records: list[Record]) -> None:
        """Rewrite a legacy journal as ``records`` (in this format), atomically."""
        tmp = self.path.with_name(self.path.name + ".upgrade")
        with tmp.open("wb") as f:
            for record in records:
                f.write(encode_line(record))
            f.flush()
            os.fsync(f.fileno())
        self._file.close()
        os.replace(tmp, self.path)
        self._file = self.path.open("ab")
        self._size = self._file.tell()
        self._count = len(records)
        self.legacy = False
        log.warning("journal %s: upgraded from protocol 1 (added checksums)", self.path)

    @property
    def next_seq(self) -> int:
        return self._count + 1

    def append(self, record: Record) -> None:
        """Write and fsync one line; on failure nothing of it stays in the file.

        Raises:
            JournalError: the write failed (the batch must not be acknowledged).
        """
        line = encode_line(record)
        try:
            self._file.write(line)
            self._sync()
        except OSError as exc:
            try:  # leave no fragment the next batch would be appended onto
                self._file.truncate(self._size)
                self._file.seek(self._size)
                self._sync()
            except OSError:
                pass
            raise JournalError(f"journal {self.path}: cannot write: {exc}") from exc
        self._size += len(line)
        self._count += 1

    def _sync(self) -> None:
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()


def _is_legacy(line: bytes) -> bool:
    return line.lstrip().startswith(b'{"v"')
