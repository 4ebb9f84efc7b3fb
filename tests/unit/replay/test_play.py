"""Replay onto Zenoh (components/replay/play.py) on a fake session and clock: keys selected and retargeted, a
peer stood in for, the recorded pace kept (scaled), a held message moving what follows, a stop while it waits."""

from __future__ import annotations

import json

import pytest

from opportune.components.replay.play import PUBLISHES, Outgoing, play, retarget, select
from opportune.components.replay.reading import RecordingError, read_recording
from tests.conftest import ROOT

DEMO = ROOT / "recordings" / "demo.mcap"


class Clock:
    """A wall clock of the test's own: sleeping moves it on, and every reading a
    tenth of a millisecond (so a spin that reads it ends)."""

    def __init__(self, at: float = 1000.0) -> None:
        self.at = at

    def now(self) -> float:
        self.at += 0.0001
        return self.at

    def sleep(self, seconds: float) -> None:
        self.at += seconds


def test_replay_selects_keys_retargets_and_stands_in_for_a_peer():
    rec = read_recording(DEMO)
    states = select(rec, ["data/state"])
    assert states and all(m.topic == "opportune/demo/data/state" for m in states)
    assert select(rec, replace="subtask") == states
    task = {m.topic.split("/", 2)[2] for m in select(rec, replace="task")}
    # every row the task layer writes (a list by hand beside the table had lost events and decisions)
    assert task == {"data/command", "data/pool", "data/schedule", "data/solve/request", "data/solve/reply",
                    "data/events", "data/decisions"}  # fmt: skip
    assert PUBLISHES["user"] == ["data/status/*", "data/user/request", "data/user/reply", "data/refused"]
    assert "data/log" not in {key for keys in PUBLISHES.values() for key in keys}  # every peer's, on one key
    moved = select(rec, ["data/world"], robot="r2")
    assert moved and all(m.topic == "opportune/r2/data/world" for m in moved)
    assert all("/alive/" not in m.topic for m in select(rec))  # tokens are held, never published
    with pytest.raises(RecordingError, match="scheduler"):
        select(rec, replace="scheduler")
    assert retarget("opportune/a/data/state", "b") == "opportune/b/data/state"
    # a payload naming its robot names the new one; the rest is as recorded
    moved_states = select(rec, ["data/state"], robot="r2")
    assert all(json.loads(m.data)["robot"] == "r2" for m in moved_states)
    assert [json.loads(m.data)["location"] for m in moved_states] == [json.loads(m.data)["location"] for m in states]


def test_replay_keeps_the_recorded_pace_scaled_by_speed():
    ms = 1_000_000
    messages = [Outgoing(topic="k", schema=None, data=b"{}", log_time_ns=t * ms) for t in (0, 40, 80, 120)]
    clock, seen = Clock(), []
    wall0 = clock.at + 0.1
    sent = play(messages, lambda m: seen.append(clock.at), log0_ns=0, wall0=wall0, speed=2.0,
                now=clock.now, sleep=clock.sleep)  # fmt: skip
    assert sent == 4
    lateness = [s - (wall0 + k * 0.020) for k, s in enumerate(seen)]
    assert all(0 <= x < 0.0005 for x in lateness), lateness  # each at its time (twice as fast), never early


def test_a_held_message_moves_everything_after_it():
    ms = 1_000_000
    messages = [Outgoing(topic="k", schema=None, data=b"{}", log_time_ns=t * ms) for t in (0, 20, 40)]
    clock, seen = Clock(), []

    def hold(m: Outgoing) -> float:  # the second waits 30 ms for its cause
        if m.log_time_ns == 20 * ms:
            clock.sleep(0.03)
            return 0.03  # what it waited, as the command gate measures it
        return 0.0

    wall0 = clock.at + 0.01
    play(messages, lambda m: seen.append(clock.at), log0_ns=0, wall0=wall0, hold=hold, now=clock.now,
         sleep=clock.sleep)  # fmt: skip
    assert seen[2] - wall0 >= 0.07  # due 20 ms after the held one was released, never earlier
    assert seen[2] - seen[1] < 0.0205  # and moved by the one wait only: the recorded 20 ms apart


def test_replay_stops_when_told_while_it_waits():
    messages = [Outgoing(topic="k", schema=None, data=b"{}", log_time_ns=t * 1_000_000_000) for t in (0, 60)]
    clock, seen = Clock(), list[Outgoing]()
    sent = play(messages, seen.append, log0_ns=0, wall0=clock.at, stop=lambda: clock.at > 1030.0,
                now=clock.now, sleep=clock.sleep)  # fmt: skip
    assert sent == 1 and clock.at < 1031.0  # woke within a tenth of a second of the stop, not at the next's time
