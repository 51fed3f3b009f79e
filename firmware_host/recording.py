"""Glove recordings (.glv): raw serial bytes with receive timestamps (spec: PROTOCOL.md §4)."""

from __future__ import annotations

import io
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO, Iterator

MAGIC = b"HPGLOVE1"
VERSION = 1
_HEADER = struct.Struct("<8sHHIdQ")   # 32 bytes
_CHUNK = struct.Struct("<dI")         # 12 bytes
MAX_CHUNK_BYTES = 1 << 20


class RecordingFormatError(ValueError):
    """Not a glove recording, or a damaged one."""


@dataclass(frozen=True)
class Chunk:
    t_s: float
    data: bytes


class GloveRecordingWriter:
    """Append chunks as they are read from the port. Times are seconds since the recording began."""

    def __init__(self, path: str | Path | BinaryIO, baud: int = 460800, start_s: float = 0.0) -> None:
        self._own = not hasattr(path, "write")
        self._f: BinaryIO = open(path, "wb") if self._own else path  # type: ignore[assignment]
        self._f.write(_HEADER.pack(MAGIC, VERSION, 0, int(baud), float(start_s), 0))
        self._last_t = 0.0
        self.bytes_written = 0

    def write(self, t_s: float, data: bytes) -> None:
        if not data:
            return
        t = max(float(t_s), self._last_t)  # keep times non-decreasing whatever the caller's clock did
        self._last_t = t
        for i in range(0, len(data), MAX_CHUNK_BYTES):
            part = bytes(data[i:i + MAX_CHUNK_BYTES])
            self._f.write(_CHUNK.pack(t, len(part)))
            self._f.write(part)
            self.bytes_written += len(part)

    def close(self) -> None:
        self._f.flush()
        if self._own:
            self._f.close()

    def __enter__(self) -> "GloveRecordingWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass
class GloveRecordingReader:
    path: Path
    baud: int = 0
    start_s: float = 0.0
    truncated: bool = False

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        with open(self.path, "rb") as f:
            head = f.read(_HEADER.size)
        if len(head) < _HEADER.size or head[:8] != MAGIC:
            raise RecordingFormatError(f"{self.path}: not a HandPilot glove recording (no {MAGIC.decode()} header)")
        _magic, version, _r, baud, start_s, _r2 = _HEADER.unpack(head)
        if version != VERSION:
            raise RecordingFormatError(f"{self.path}: glove recording version {version} is not supported")
        self.baud, self.start_s, self.truncated = baud, start_s, False

    def chunks(self) -> Iterator[Chunk]:
        with open(self.path, "rb") as f:
            f.seek(_HEADER.size)
            last_t = 0.0
            while True:
                head = f.read(_CHUNK.size)
                if not head:
                    return
                if len(head) < _CHUNK.size:
                    self.truncated = True
                    return
                t_s, n = _CHUNK.unpack(head)
                if not (0 < n <= MAX_CHUNK_BYTES) or not (t_s == t_s) or t_s < last_t - 1e-9:
                    raise RecordingFormatError(f"{self.path}: damaged chunk at byte {f.tell() - _CHUNK.size}")
                data = f.read(n)
                if len(data) < n:
                    self.truncated = True
                    if data:
                        yield Chunk(t_s, data)
                    return
                last_t = t_s
                yield Chunk(t_s, data)

    def duration_s(self) -> float:
        t = 0.0
        for c in self.chunks():
            t = c.t_s
        return t


def write_recording(path: str | Path, chunks: list[tuple[float, bytes]], baud: int = 460800) -> None:
    with GloveRecordingWriter(path, baud) as w:
        for t, data in chunks:
            w.write(t, data)


def is_glove_recording(path: str | Path) -> bool:
    try:
        with open(path, "rb") as f:
            return f.read(8) == MAGIC
    except OSError:
        return False


def read_all_bytes(path: str | Path) -> bytes:
    buf = io.BytesIO()
    for c in GloveRecordingReader(path).chunks():
        buf.write(c.data)
    return buf.getvalue()
