"""What a soak measures of each process and of the data folder, read from /proc and the disk.

:func:`usage` is one process's resident memory, open files and threads;
:func:`parse_status` is pure (the text of ``/proc/<pid>/status``), so it is
tested without a process.  :func:`folder_bytes` is what a folder's files
take (the recordings', the journal's).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Usage:
    rss_kib: int
    threads: int
    open_files: int


def parse_status(text: str) -> tuple[int, int]:
    """(VmRSS in KiB, Threads) from the text of ``/proc/<pid>/status``."""
    rss = threads = 0
    for line in text.splitlines():
        if line.startswith("VmRSS:"):
            rss = int(line.split()[1])
        elif line.startswith("Threads:"):
            threads = int(line.split()[1])
    return rss, threads


def usage(pid: int) -> Usage | None:
    """One process now, or None if it is gone."""
    try:
        rss, threads = parse_status(Path(f"/proc/{pid}/status").read_text())
        files = len(os.listdir(f"/proc/{pid}/fd"))
    except (OSError, ValueError):
        return None
    return Usage(rss_kib=rss, threads=threads, open_files=files)


def folder_bytes(folder: Path, pattern: str = "*") -> int:
    """Bytes of the files under ``folder`` matching ``pattern`` (0 if there is no folder)."""
    total = 0
    for p in folder.rglob(pattern) if folder.is_dir() else []:
        try:
            if p.is_file():
                total += p.stat().st_size
        except OSError:
            continue  # deleted meanwhile (retention)
    return total
