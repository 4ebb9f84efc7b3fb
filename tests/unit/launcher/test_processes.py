"""A peer's log file stays bounded over a long run (components/launcher/processes.py, PeerLog)."""

from __future__ import annotations

from pathlib import Path

from opportune.components.launcher.processes import PeerLog


def test_a_peers_log_turns_at_its_size_and_keeps_the_one_before(tmp_path: Path) -> None:
    path = tmp_path / "task.log"
    log = PeerLog(path, max_bytes=10_000)
    lines = [f"{k:05d} INFO a line of the task layer\n" for k in range(3000)]  # about 100 KB
    for line in lines:
        log.write(line)
    log.close()
    files = sorted(p.name for p in tmp_path.iterdir())
    assert files == ["task.log", "task.log.1"]  # the file and the one before it, no more
    assert path.stat().st_size <= 10_000 and (tmp_path / "task.log.1").stat().st_size <= 10_000
    together = (tmp_path / "task.log.1").read_text() + path.read_text()
    assert together.endswith(lines[-1]) and lines[-1] in path.read_text()  # the newest lines kept, in order
    kept = together.splitlines(keepends=True)
    assert kept == lines[-len(kept):]
    # appended to across restarts, as before
    again = PeerLog(path, max_bytes=10_000)
    again.write("after the restart\n")
    again.close()
    assert path.read_text().endswith("after the restart\n")
