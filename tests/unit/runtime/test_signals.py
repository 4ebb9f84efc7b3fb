"""A stop signal never hangs the process it stops.

Each case runs in a child process of its own (a hang there is a timeout here, and
this test process keeps its own signal handlers)."""

from __future__ import annotations

import random
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from opportune.components.runtime.signals import StopFlag

# The main thread waits in slices of no time, the way a launcher's loop waits on its stop
# flag in 50 ms slices but far more often, so a signal lands inside Event.wait's lock.
WAITING = textwrap.dedent("""
    from opportune.components.runtime.signals import stop_on_signals
    stop = stop_on_signals()
    print("waiting", flush=True)
    while not stop.wait(0.0):
        pass
    print(stop.heard, flush=True)
""")

# The peer's loop takes its wire log's lines under the wire log's lock; a signal landing
# there must not log (a handler that did waited on that lock for ever).
HOLDING_THE_WIRE_LOG = textwrap.dedent("""
    import logging, os, signal
    from opportune.components.runtime.signals import stop_on_signals
    from opportune.components.runtime.wirelog import WireLog
    stop = stop_on_signals()
    wire = WireLog("world", lambda: 0)
    logging.getLogger().addHandler(wire)
    logging.getLogger().setLevel(logging.INFO)
    with wire._guard:
        os.kill(os.getpid(), signal.SIGTERM)
        for _ in range(1000):  # the handler runs between two of these steps
            pass
    logging.getLogger("opportune.peer").info("after the signal")
    print(stop.heard, [line.message for line in wire.take()], flush=True)
""")


def _child(script: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)  # fmt: skip


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_stops_a_main_thread_that_waits_on_the_flag_every_time(signum: int) -> None:
    # Before, the handler called Event.set, whose lock the waiting main thread held for a
    # moment in every wait: here more than half of such children hung for good.
    rng = random.Random(7)
    hung = 0
    for _ in range(25):
        child = _child(WAITING)
        assert child.stdout is not None
        assert child.stdout.readline().strip() == "waiting"
        time.sleep(rng.uniform(0.0, 0.01))
        child.send_signal(signum)
        try:
            out, err = child.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            hung += 1
            child.kill()
            child.communicate()
            continue
        assert child.returncode == 0, err
        assert out.strip() == signal.Signals(signum).name
    assert hung == 0, f"{hung} of 25 children did not stop after {signal.Signals(signum).name}"


def test_a_signal_landing_while_the_wire_log_is_held_logs_nothing_and_returns() -> None:
    child = _child(HOLDING_THE_WIRE_LOG)
    try:
        out, err = child.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        child.kill()
        child.communicate()
        pytest.fail("the signal handler waited on the wire log's lock")
    assert child.returncode == 0, err
    # the flag names the signal; the only line logged is the one logged after it
    assert out.strip() == "SIGTERM ['after the signal']"


def test_the_flag_set_by_a_thread_wakes_a_waiter_and_names_no_signal() -> None:
    flag = StopFlag()
    assert not flag.is_set() and flag.wait(0.01) is False
    flag.set()
    assert flag.is_set() and flag.wait(5) is True and flag.wait() is True
    assert flag.heard is None


def test_a_flag_set_by_a_signal_number_is_seen_by_is_set_and_wait_without_its_lock() -> None:
    flag = StopFlag()
    flag.signum = signal.SIGTERM  # what the handler writes for the stop itself
    assert flag.is_set() and flag.wait(0) is True and flag.heard == "SIGTERM"
    assert not super(StopFlag, flag).is_set()  # the event's own flag untouched: no lock was taken


# Ctrl-C twice: the second asks the stop to hurry (the launcher kills the peers left); one press
# delivered twice within milliseconds (a wrapper passing the terminal's SIGINT on) is one.
TWICE = textwrap.dedent("""
    import os, signal, time
    from opportune.components.runtime.signals import SAME_PRESS_S, stop_on_signals
    stop = stop_on_signals()
    os.kill(os.getpid(), signal.SIGINT)
    stop.wait(5)
    os.kill(os.getpid(), signal.SIGINT)  # the same press, passed on
    for _ in range(1000):  # the handler runs between two of these steps
        pass
    first = (stop.count, stop.again)
    time.sleep(SAME_PRESS_S + 0.05)
    os.kill(os.getpid(), signal.SIGTERM)
    for _ in range(1000):
        pass
    print(first, (stop.count, stop.again), stop.heard, flush=True)
""")


def test_a_second_signal_asks_to_hurry_but_the_same_one_delivered_twice_does_not() -> None:
    child = _child(TWICE)
    out, err = child.communicate(timeout=20)
    assert child.returncode == 0, err
    assert out.strip() == "(1, False) (2, True) SIGINT"


def test_a_stop_hurries_on_a_signal_after_it_began_or_on_a_second_one() -> None:
    ended_on_its_own = StopFlag()  # the demo's morning over, or a peer failed: no signal yet
    hurry = ended_on_its_own.hurry()
    assert not hurry()
    ended_on_its_own.count = 1  # Ctrl-C while the peers stop
    assert hurry()
    by_ctrl_c = StopFlag()
    by_ctrl_c.count, by_ctrl_c.signum = 1, signal.SIGINT  # the stop began with the first Ctrl-C
    hurry = by_ctrl_c.hurry()
    assert not hurry()
    by_ctrl_c.count = 2
    assert hurry()
    twice_already = StopFlag()
    twice_already.count = 2  # both came before the stop began
    assert twice_already.hurry()()
