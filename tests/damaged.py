"""Damaged copies of the committed demo recording, for the readers' tests (unit and integration)."""

from __future__ import annotations

import shutil
from pathlib import Path

from mcap.reader import make_reader

from tests.conftest import ROOT

DEMO = ROOT / "recordings" / "demo.mcap"
CHUNK_HEADER = 1 + 8 + 8 + 8 + 8 + 4 + 4 + len("zstd") + 8  # opcode, length, times, sizes, crc, compression, data length


def chunks(path: Path) -> list[tuple[int, int]]:
    """(start, length) of each chunk, from the summary."""
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    return sorted((c.chunk_start_offset, c.chunk_length) for c in summary.chunk_indexes)


def damaged_demo(tmp_path: Path, at: float = 1 / 3, name: str = "damaged.mcap") -> tuple[Path, int]:
    """A copy of the demo with 8 bytes overwritten in the chunk data at or after ``at`` of the way in."""
    copy = tmp_path / name
    shutil.copyfile(DEMO, copy)
    data = bytearray(copy.read_bytes())
    target = int(len(data) * at)
    start, length = next((s, n) for s, n in chunks(copy) if s + n - 8 > max(target, s + CHUNK_HEADER))
    offset = max(target, start + CHUNK_HEADER)
    data[offset : offset + 8] = b"\xde\xad\xbe\xef" * 2
    copy.write_bytes(bytes(data))
    return copy, offset
