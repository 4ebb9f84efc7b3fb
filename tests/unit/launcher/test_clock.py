"""The mission clock's service (components/launcher/clock.py) on a fake session: no Zenoh.

The owner answers ``srv/clock`` in every namespace of its deployment with the
clock and the building's day; a launcher of another host asks until the owner
answers, takes the owner's epoch less the estimated offset of its wall clock,
and refuses another speed; the owner waits for the other hosts' peers before
it picks the epoch, and names the missing ones when they do not come."""

from __future__ import annotations

import threading
import time
from typing import Any, cast

import pytest
import zenoh

from opportune.components.launcher.clock import ClockService, owns_clock
from opportune.components.launcher.deployment import load_deployment
from opportune.components.launcher.failures import LaunchError
from opportune.components.layer.testing import FakeQuery, FakeSample, FakeSession
from opportune.components.runtime.clock import MissionClock
from opportune.schemas.clock import ClockStart
from opportune.schemas.codec import decode, encode

TWO_HOSTS = (
    'robot = "clk"\nrecord = false\n[hosts.base]\n[hosts.rbot]\n'
    '[[peers]]\nname = "scheduler"\nkind = "scheduler"\nhost = "base"\n'
    '[[peers]]\nname = "user"\nkind = "user"\nhost = "rbot"\n'
    '[[peers]]\nname = "task"\nkind = "task"\nhost = "rbot"\nrobot = "r2"\n'
)


class _Reply:
    def __init__(self, key: str) -> None:
        self.ok = FakeSample(key, b"")
        self.ok.key_expr = key


class ClockSession(FakeSession):
    """A FakeSession whose liveliness also answers a get with the tokens the test says are up."""

    tokens: list[str]

    def __init__(self) -> None:
        super().__init__()
        self.tokens = []

    def liveliness(self) -> Any:
        base: Any = super().liveliness()
        base.get = lambda key, timeout=None: [
            _Reply(t) for t in self.tokens if zenoh.KeyExpr(key).intersects(zenoh.KeyExpr(t))
        ]
        return base


def service(session: FakeSession, host: str | None, *, speed: float = 60.0, epoch: float | None = None,
            ready_timeout_s: float = 2.0, tmp_path: Any) -> ClockService:  # fmt: skip
    path = tmp_path / "two.toml"
    path.write_text(TWO_HOSTS)
    d = load_deployment(path)
    local = {p.label for p in d.file.peers if p.host == host}
    return ClockService(cast(zenoh.Session, session), d, robot="clk", host=host, speed=speed, epoch=epoch,
                        ready_timeout_s=ready_timeout_s, connect=["tcp/10.0.0.1:7447"], local=local,
                        still_starting=lambda: None)  # fmt: skip


def owner_answering(session: FakeSession, start: ClockStart, ahead_s: float) -> threading.Thread:
    """A clock owner on another host whose wall clock is ``ahead_s`` ahead: it answers every ask."""

    def answer() -> None:
        answered = 0
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline:
            while answered < len(session.asked):
                asked = session.asked[answered]
                answered += 1
                told = ClockStart(epoch=start.epoch, speed=start.speed, host=start.host,
                                  answered_at=time.time() + ahead_s)  # fmt: skip
                reply = type("Reply", (), {"ok": FakeSample(asked.key, encode(told)), "err": None})()
                asked.on_reply(reply)
                asked.on_end()
            time.sleep(0.001)

    thread = threading.Thread(target=answer, daemon=True)
    thread.start()
    return thread


def test_the_clock_is_owned_by_the_clock_host_unless_an_epoch_is_given(tmp_path):
    s = service(FakeSession(), "base", tmp_path=tmp_path)
    assert s.deployment.clock_host == "base" and s.owns
    assert not service(FakeSession(), "rbot", tmp_path=tmp_path).owns
    assert not owns_clock(s.deployment, "base", 1.0e9)  # --epoch: nobody picks it
    given = service(FakeSession(), "rbot", epoch=1.0e9, tmp_path=tmp_path).start()
    assert (given.epoch, given.speed) == (1.0e9, 60.0)


def test_the_owner_answers_srv_clock_in_every_namespace_with_the_clock_and_the_day(tmp_path):
    session = FakeSession()
    s = service(session, "base", tmp_path=tmp_path)
    clock = MissionClock(1_700_000_000.0, 60.0)
    s.answer(clock, s.day(clock))
    assert set(session.queryables) == {"opportune/clk/srv/clock", "opportune/r2/srv/clock"}
    query = FakeQuery(session, "opportune/r2/srv/clock", None)  # an empty query asks too
    session.queryables["opportune/r2/srv/clock"].callback(query)  # type: ignore[misc]
    ((how, payload),) = query.replies
    told = decode(payload, ClockStart)
    assert how == "ok" and (told.epoch, told.speed, told.host) == (1_700_000_000.0, 60.0, "base")
    bad = FakeQuery(session, "opportune/clk/srv/clock", b'{"type": "nonsense"}')
    session.queryables["opportune/clk/srv/clock"].callback(bad)  # type: ignore[misc]
    assert [how for how, _ in bad.replies] == ["err"]
    s.close()
    assert set(session.undeclared) >= {"opportune/clk/srv/clock", "opportune/r2/srv/clock"}


def test_another_host_takes_the_owners_epoch_less_the_offset_of_its_wall_clock(tmp_path):
    session = FakeSession()
    s = service(session, "rbot", tmp_path=tmp_path)
    owner_answering(session, ClockStart(epoch=5_000.0, speed=60.0, host="base", answered_at=0.0), ahead_s=3.0)
    clock = s.start()
    assert len(session.asked) == 5  # CLOCK_SAMPLES round trips, the shortest kept
    assert abs(s.offset_s - 3.0) < 0.05 and s.round_trip_s < 0.5
    assert abs(clock.epoch - (5_000.0 - s.offset_s)) < 1e-9 and clock.speed == 60.0
    assert s.told is not None and s.told.host == "base"


def test_another_host_at_another_speed_is_refused_saying_so(tmp_path):
    session = FakeSession()
    s = service(session, "rbot", speed=30.0, tmp_path=tmp_path)
    owner_answering(session, ClockStart(epoch=5_000.0, speed=60.0, host="base", answered_at=0.0), ahead_s=0.0)
    with pytest.raises(LaunchError, match="this host's clock runs at x30, the clock's owner base at x60"):
        s.start()


def test_the_owner_waits_for_the_other_hosts_peers_and_names_those_that_never_come(tmp_path):
    session = ClockSession()
    session.unserved.add("opportune/clk/srv/clock")  # no launcher answers yet: the mission is not running
    s = service(session, "base", ready_timeout_s=0.3, tmp_path=tmp_path)
    session.tokens = ["opportune/clk/alive/user"]  # r2's task is not up
    with pytest.raises(LaunchError, match=r"on the other hosts: r2/task \(hosts rbot"):
        s.start()
    session.tokens.append("opportune/r2/alive/task")
    before = time.time()
    clock = s.start()
    assert before <= clock.epoch <= time.time()  # picked once every other host's peers are up
