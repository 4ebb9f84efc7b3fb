"""A morning scored from its recording (components/bench/recorded.py): the same
figures as a run in process, read from the statuses, decisions, plans and
commands a recording holds."""

from __future__ import annotations

from pathlib import Path

from opportune.components.bench.mornings import morning
from opportune.components.bench.mornings_suspicious import suspicious
from opportune.components.bench.play import Played, measure, play
from opportune.components.bench.recorded import played_from, score
from opportune.components.replay.reading import Recorded, Recording
from opportune.schemas.codec import encode
from opportune.schemas.commands import StartSubtask
from opportune.schemas.schedule import Schedule


def recording_of(seed: int) -> tuple[Recording, Played]:
    """Morning ``seed`` played in process, its messages as the recorder would have them."""
    p = play(morning(seed), policy="weighed")
    task = p.task
    assert task is not None
    msgs: list[tuple[int, str, bytes]] = []
    for s in p.statuses:
        msgs.append((s.t_s, f"opportune/bench/data/status/{s.task_id}", encode(s)))
    for d in p.decisions:
        msgs.append((d.t_s, "opportune/bench/data/decisions", encode(d)))
    for t, entries in p.schedules:
        msgs.append((t, "opportune/bench/data/schedule", encode(Schedule(robot="bench", computed_at_s=t,
                                                                         entries=entries))))  # fmt: skip
    subtasks = {s.id: s for h in task.pool.kept.tasks.values() for s in h.task.subtasks}
    for r in p.runs:
        sub = subtasks.get(r.subtask_id)
        if sub is not None:
            cmd = StartSubtask(subtask=sub, t_s=r.start_s, expected_end_s=r.start_s + 60)
            msgs.append((r.start_s, "opportune/bench/data/command", encode(cmd)))
    msgs.sort(key=lambda m: m[0])
    rec = Recording(path=Path("morning.mcap"), messages=[Recorded(topic, None, t * 10**9, t * 10**9, data)
                                                         for t, topic, data in msgs],
                    metadata={}, schemas={}, channels={})  # fmt: skip
    return rec, p


def test_a_recorded_morning_scores_as_the_run_in_process() -> None:
    for seed in (5, 7):  # morning 7 has the one task cancelled within 60 s of starting
        rec, p = recording_of(seed)
        m = measure(p)
        s = score(played_from(rec))
        assert s.done == m.done and s.cancelled == m.cancelled and s.cancelled_soon == m.cancelled_soon
        assert s.requests == m.accepted + m.refused and s.refused == m.refused
        assert len(s.found) == len(suspicious(p))
        assert played_from(rec).owner_cancelled == p.owner_cancelled
    assert s.cancelled_soon == 1


def test_a_recording_that_does_not_read_is_said_with_its_name_not_a_traceback(tmp_path, capsys) -> None:
    from opportune.components.bench.recorded import main

    assert main([]) == 2 and "usage:" in capsys.readouterr().err
    assert main([str(tmp_path / "nothere.mcap")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "nothere.mcap" in err and "[file_not_found]" in err, err
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap at all")
    assert main([str(tmp_path / "junk.mcap")]) == 2 and "junk.mcap" in capsys.readouterr().err
