"""Campaign checkpoints: the completed chunks of a campaign in one append-only file.

Format (version 1): the 16 bytes :data:`FILE_MAGIC`, then records, each
``b"REC1" | payload length (8 bytes, little endian) | CRC-32 of the payload (4 bytes) | payload``.
The first record is the campaign's identity (UTF-8 JSON: scenario, pairs, distributions, seed,
tolerances, method, every loop's description, the toolkit's version); each later record is one
completed chunk: a JSON line (the chunk's runs, failure messages, each array's name, dtype and
shape) and the arrays' bytes (plain numbers, no pickles: a checkpoint cannot run code).

Why append-only, not a new file and ``os.replace`` per chunk: a rewrite copies every completed
run on every chunk (quadratic in the campaign: 100 000 runs of six pairs would rewrite tens of
MB hundreds of times), an append writes the new chunk only. Each append is whole or absent for
a reader: a record counts only when its length and checksum are complete, so a write cut short
(a killed process, a full disk, a crash) leaves a torn tail that is detected, ignored and cut
off before the next append; the chunk it held is simply run again. The file is created with
its identity record in one ``os.replace``, so it never exists without one. A bad record with
data after it is corruption, not a torn write, and the file is refused. Each record reaches the
operating system at once (it survives the process) and the disk at most :data:`SYNC_S` later.
"""

from __future__ import annotations

import json
import os
import struct
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from omr_freq.errors import CheckpointError

__all__ = [
    "FILE_MAGIC",
    "SYNC_S",
    "Checkpoint",
    "decode_arrays",
    "differences",
    "encode_arrays",
    "frame",
    "read_checkpoint",
]

#: The first bytes of every checkpoint file.
FILE_MAGIC = b"omr-freq ckpt 1\n"
_REC = b"REC1"
_HEAD = struct.Struct("<4sQI")  # magic, payload length, crc32
#: Longest time in s between two forced writes to the disk (fsync) of a checkpoint.
SYNC_S = 1.0


def frame(payload: bytes) -> bytes:
    """A record: its header (magic, length, CRC-32) and the payload."""
    return _HEAD.pack(_REC, len(payload), zlib.crc32(payload)) + payload


def encode_arrays(arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> bytes:
    """A chunk record's payload: one JSON line (``meta`` and each array's name, dtype and shape)
    and the arrays' bytes after it, in that order (plain numbers: nothing to unpickle)."""
    parts = [np.ascontiguousarray(a) for a in arrays.values()]
    layout = [[k, a.dtype.str, list(a.shape)] for k, a in zip(arrays, parts, strict=True)]
    head = json.dumps({"meta": meta, "arrays": layout}).encode()
    return b"".join([head, b"\n", *(a.tobytes() for a in parts)])


def decode_arrays(payload: bytes) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The arrays and the meta of a chunk record."""
    end = payload.index(b"\n")
    head = json.loads(payload[:end].decode())
    arrays, off = {}, end + 1
    for name, dtype, shape in head["arrays"]:
        dt = np.dtype(dtype)
        if dt.hasobject:
            raise ValueError(f"array {name!r} has an object dtype")
        n = dt.itemsize * int(np.prod(shape, dtype=np.int64))
        if off + n > len(payload):
            raise ValueError(f"array {name!r} runs past the record")
        arrays[name] = np.frombuffer(payload, dtype=dt, count=n // dt.itemsize,
                                     offset=off).reshape(shape).copy()  # fmt: skip
        off += n
    if off != len(payload):
        raise ValueError("bytes left after the arrays")
    return arrays, head["meta"]


@dataclass
class _Scan:
    identity: dict[str, Any]
    payloads: list[bytes]
    end: int  # end of the last whole record
    size: int

    @property
    def torn_bytes(self) -> int:
        return self.size - self.end


def _scan(path: Path) -> _Scan:
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise CheckpointError(f"checkpoint {str(path)!r} cannot be read: {exc.strerror}") from None
    where = f"checkpoint {str(path)!r}"
    if not data.startswith(FILE_MAGIC):
        raise CheckpointError(
            f"{where} is not an omr-freq campaign checkpoint (it does not start with "
            f"{FILE_MAGIC!r}); choose another file, or delete it"
        )
    off, size, payloads = len(FILE_MAGIC), len(data), []
    while off < size:
        if size - off < _HEAD.size:
            break  # a torn header
        magic, length, crc = _HEAD.unpack_from(data, off)
        end = off + _HEAD.size + length
        if magic != _REC:
            raise CheckpointError(
                f"{where} is corrupted: no record starts at byte {off}; delete it to start over"
            )
        if end > size:
            break  # a torn payload
        payload = data[off + _HEAD.size : end]
        if zlib.crc32(payload) != crc:
            if end == size:
                break  # the last record, cut short where its length was already written
            raise CheckpointError(
                f"{where} is corrupted: the record at byte {off} fails its checksum and more "
                "follows; delete it to start over"
            )
        payloads.append(payload)
        off = end
    if not payloads:
        raise CheckpointError(
            f"{where} is corrupted: its identity record is missing or damaged; delete it to "
            "start over"
        )
    try:
        identity = json.loads(payloads[0].decode())
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise CheckpointError(
            f"{where} is corrupted: its identity record is not JSON; delete it to start over"
        ) from None
    return _Scan(identity, payloads[1:], off, size)


def read_checkpoint(path: str | Path) -> tuple[dict[str, Any], list[tuple[dict, dict]], int]:
    """A checkpoint read without changing it: identity, chunk records (arrays, meta) and the
    bytes of a torn tail (0 when the last write completed).

    Raises
    ------
    CheckpointError
        Not a checkpoint, or corrupted.
    """
    scan = _scan(Path(path))
    records = []
    for k, payload in enumerate(scan.payloads):
        try:
            records.append(decode_arrays(payload))
        except (ValueError, TypeError, KeyError, UnicodeDecodeError) as exc:
            raise CheckpointError(
                f"checkpoint {str(path)!r} is corrupted: chunk record {k} cannot be decoded "
                f"({exc}); delete it to start over"
            ) from None
    return scan.identity, records, scan.torn_bytes


def differences(stored: dict[str, Any], current: dict[str, Any]) -> list[str]:
    """What differs between two identities, one phrase per key (long texts: around the first
    differing character)."""
    out = []
    for key in sorted(set(stored) | set(current)):
        a, b = stored.get(key, "(absent)"), current.get(key, "(absent)")
        if a == b:
            continue
        if isinstance(a, dict) and isinstance(b, dict):
            out += [f"{key}: {d}" for d in differences(a, b)]
            continue
        ta, tb = json.dumps(a), json.dumps(b)
        if max(len(ta), len(tb)) > 80:
            i = next((k for k, (x, y) in enumerate(zip(ta, tb, strict=False)) if x != y),
                     min(len(ta), len(tb)))  # fmt: skip
            lo = max(0, i - 30)
            ta, tb = f"...{ta[lo : i + 40]}...", f"...{tb[lo : i + 40]}..."
        out.append(f"{key} is {ta} in the file, {tb} now")
    return out


@dataclass
class Checkpoint:
    """An open checkpoint: its identity, the chunk records read, appends as chunks complete.

    Open it with :meth:`open`; it holds an exclusive lock on the file (where the platform has
    ``fcntl``), so two campaigns cannot write into one file.
    """

    path: Path
    identity: dict[str, Any]
    records: list[tuple[dict, dict]] = field(default_factory=list)
    torn_bytes: int = 0
    _file: Any = field(default=None, repr=False)
    _synced: float = field(default=0.0, repr=False)

    @classmethod
    def open(cls, path: str | Path, identity: dict[str, Any]) -> Checkpoint:
        """Create ``path`` with ``identity``, or open it and check that it holds the same
        campaign (:class:`~omr_freq.errors.CheckpointError` naming what differs otherwise);
        a torn tail is cut off."""
        path = Path(path)
        identity = json.loads(json.dumps(identity))  # as it reads back
        if not path.exists():
            _create(path, identity)
        f = open(path, "r+b")
        try:
            _lock(f, path)
            stored, records, torn = read_checkpoint(path)
            diff = differences(stored, identity)
            if diff:
                raise CheckpointError(
                    f"checkpoint {str(path)!r} holds another campaign: {'; '.join(diff)}. Use "
                    "another file for this campaign, or delete it to start over"
                )
            f.seek(0, os.SEEK_END)
            if torn:
                f.truncate(f.tell() - torn)
                f.seek(0, os.SEEK_END)
        except BaseException:
            f.close()
            raise
        return cls(path, identity, records, torn, f, time.monotonic())

    def append(self, arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
        """Append one chunk record.

        It is handed to the operating system before this returns, so it survives the process
        (a kill, the OOM killer); it is forced to the disk (fsync) at most every
        :data:`SYNC_S` seconds and on :meth:`close`, so a crash of the machine loses at most
        the chunks of that last second (run again on resume; a torn record is ignored).
        """
        self._file.write(frame(encode_arrays(arrays, meta)))
        self._file.flush()
        if time.monotonic() - self._synced >= SYNC_S:
            self._sync()

    def _sync(self) -> None:
        os.fsync(self._file.fileno())
        self._synced = time.monotonic()

    def close(self) -> None:
        """Force what was appended to the disk and release the file."""
        if self._file is not None:
            try:
                self._sync()
            finally:
                self._file.close()
                self._file = None

    def __enter__(self) -> Checkpoint:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _create(path: Path, identity: dict[str, Any]) -> None:
    from omr_freq.io import atomic_path

    with atomic_path(path, "checkpoint") as tmp:
        tmp.write_bytes(FILE_MAGIC + frame(json.dumps(identity, sort_keys=True).encode()))


def _lock(f: Any, path: Path) -> None:
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not on Linux or macOS
        return
    try:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        raise CheckpointError(
            f"checkpoint {str(path)!r} is in use by another campaign; wait for it to finish or "
            "choose another file"
        ) from None
