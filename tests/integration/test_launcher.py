"""``opportune up`` and ``opportune demo`` as a user runs them: real processes."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time

import pytest

from opportune.components.runtime.signals import SAME_PRESS_S
from tests.conftest import ROOT, until
from tests.integration.programs import OPPORTUNE, up

pytestmark = pytest.mark.slow  # every test here starts processes

LAYERS = ROOT / "tests" / "fixtures" / "layers.toml"


def alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def gone(pids: list[int], timeout_s: float = 10.0) -> list[int]:
    """The pids still running after ``timeout_s``."""
    until("every pid gone", lambda: not any(alive(p) for p in pids), timeout_s, give_up=True)
    return [p for p in pids if alive(p)]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_up_starts_every_peer_and_stops_them_all_cleanly(sig):
    launched = up(LAYERS, f"up-{sig.name}")
    try:
        launched.wait_for(r"deployment .* up: robot up-")
        pids = launched.pids()
        assert {"scheduler", "subtask", "task", "user"} <= set(pids)  # (a recorder may join)
        assert all(alive(p) for p in pids.values()), "\n".join(launched.lines)
        # asked where it is (what the launcher asks a peer that does not stop): every thread's
        # stack in its log, and it goes on
        os.kill(pids["task"], signal.SIGUSR1)
        until("the task layer's stacks", lambda: any(re.match(r"\s*task \| .*most recent call first", line)
                                                     for line in launched.lines), 10)  # fmt: skip
        assert alive(pids["task"]), "\n".join(launched.lines)
        launched.process.send_signal(sig)  # what Ctrl-C or a service manager does
        assert launched.process.wait(timeout=20) == 0, "\n".join(launched.lines)
        launched.reader.join(timeout=5)
        assert any(f"stopped {len(pids)} peers cleanly" in line for line in launched.lines), "\n".join(launched.lines)
        # the launcher's SIGTERM, said by the peer's loop once it has left it (its handler says nothing)
        assert any(re.match(r"\s*task \| .*got SIGTERM, stopping", line) for line in launched.lines), \
            "\n".join(launched.lines)  # fmt: skip
        assert gone(list(pids.values()), timeout_s=5.0) == [], "\n".join(launched.lines)
        # every peer's log was streamed with its name
        assert any(line.strip().startswith("task |") for line in launched.lines), "\n".join(launched.lines)
    finally:
        launched.kill()


def test_ctrl_c_again_kills_a_peer_that_does_not_stop_without_waiting_out_the_grace():
    launched = up(LAYERS, "twice")
    try:
        launched.wait_for(r"deployment .* up: robot twice")
        pids = launched.pids()
        os.kill(pids["task"], signal.SIGSTOP)  # a peer that will not stop: it cannot see its SIGTERM
        launched.process.send_signal(signal.SIGINT)
        # Ctrl-C again, a moment later (a second press, not the first passed on twice): whether the
        # stop has begun by then or not, it is hurried, long before the task layer's 5 s grace is out
        time.sleep(SAME_PRESS_S + 0.3)
        launched.process.send_signal(signal.SIGINT)
        assert launched.process.wait(timeout=20) == 1, "\n".join(launched.lines)  # not a clean stop: one was killed
        launched.reader.join(timeout=5)
        text = "\n".join(launched.lines)
        assert re.search(r"asked to stop again: killing [a-z, ]*\btask\b[a-z, ]* without waiting", text), text
        assert "did not stop within" not in text, text  # no grace waited out, no stacks asked
        assert re.search(r"stopped, but .*task exited -9", text), text
        assert gone(list(pids.values()), timeout_s=5.0) == [], text
    finally:
        launched.kill()


def test_peers_stop_by_themselves_when_the_launcher_is_killed():
    launched = up(LAYERS, "orphans")
    try:
        launched.wait_for(r"up: robot orphans")
        pids = list(launched.pids().values())
        launched.process.kill()  # no chance to stop them: they notice their parent is gone
        launched.process.wait()
        assert gone(pids) == [], "orphan peers left behind"
    finally:
        launched.kill()


def test_a_peer_that_fails_to_start_fails_the_launch(tmp_path):
    # a recorder whose folder cannot be made: the file reads, the peer itself finds out (a start
    # not on the map, which this test used once, is now refused when the file is read)
    (tmp_path / "plain").write_text("a file, not a folder")
    bad = tmp_path / "bad.toml"
    bad.write_text(LAYERS.read_text() + f'\n[[peers]]\nname = "recorder"\nkind = "recorder"\n'
                   f'config = {{ file = "{tmp_path / "plain" / "run.mcap"}" }}\n')  # fmt: skip
    launched = up(bad, "bad")
    try:
        code = launched.process.wait(timeout=60)
        launched.reader.join(timeout=5)
        text = "\n".join(launched.lines)
        assert code == 1, text
        assert "launch failed: peer recorder (recorder) exited with code 2" in text
        assert f"cannot record there: {tmp_path / 'plain'}: a file is there, not a folder" in text
        assert "Traceback" not in text
    finally:
        launched.kill()


def test_a_typo_in_a_deployment_is_bad_input(tmp_path):
    bad = tmp_path / "typo.toml"
    bad.write_text(LAYERS.read_text().replace("state_period_s", "state_periode_s"))
    r = subprocess.run([*OPPORTUNE, "up", str(bad)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "state_periode_s" in r.stderr and str(bad) in r.stderr


def test_the_demo_records_where_it_is_told_and_gives_the_scenario_time(tmp_path):
    from mcap.reader import make_reader

    target = tmp_path / "out" / "coffee.mcap"
    r = subprocess.run([*OPPORTUNE, "demo", "--scenario", "coffee_vip_after", "--speed", "600",
                        "--robot", "demo-rec", "--recording", str(target)],
                       cwd=tmp_path, capture_output=True, text=True, timeout=170)  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr
    # coffee_vip_after's windows end by 2400 s: 4 s of wall time at 600x, so the three-minute floor
    assert "gives up after 180 s of wall time" in r.stdout
    assert f"recording: {target}" in r.stdout
    with target.open("rb") as f:  # the official reader reads it back
        topics = {channel.topic for _, channel, _ in make_reader(f).iter_messages()}
    assert "opportune/demo-rec/data/status/t1-DeliverDrink" in topics
    assert not (tmp_path / "recordings").exists()  # nothing went to the default folder


def test_a_peer_that_dies_stops_the_deployment_with_its_error():
    launched = up(LAYERS, "dies")
    try:
        launched.wait_for(r"up: robot dies")
        pids = launched.pids()
        os.kill(pids["task"], signal.SIGKILL)
        assert launched.process.wait(timeout=30) == 1, "\n".join(launched.lines)
        launched.reader.join(timeout=5)
        text = "\n".join(launched.lines)
        assert re.search(r"error: peer task (\(task\) exited with code -9|is gone)", text), text
        assert gone(list(pids.values()), timeout_s=1.0) == []
    finally:
        launched.kill()
