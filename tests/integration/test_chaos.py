"""The chaos test (issue 7): every kind of peer killed with SIGKILL at a random
moment of a busy mission (deploy/chaos.toml playing deploy/scenarios/chaos.toml),
across three runs; after each, every accepted task ended done or cancelled with
a reason, none vanished from the task layer's pool, the robot never had two
subtasks under way, and no status took back what a user was told
(components/bench/chaos/checks.py, from an observer's own session).

The moments come from a seed, printed; ``OPPORTUNE_CHAOS_SEED=N`` repeats a
run's draws (``opportune bench chaos --seed N`` runs the same harness, with
more runs and kills).
"""

from __future__ import annotations

import os
import random

import pytest

from opportune.components.bench.chaos.run import chaos_deployment, report, run_once
from opportune.components.launcher.deployment import load_deployment
from tests.conftest import ROOT

pytestmark = pytest.mark.slow  # every test here starts processes

SEED = int(os.environ.get("OPPORTUNE_CHAOS_SEED") or random.SystemRandom().randrange(1_000_000))
CHAOS = ROOT / "deploy" / "chaos.toml"

# Three runs: every kind killed once.  The task layer alone in its run: its
# journal must bring back the whole pool (issue 7's durability), and any task
# it lost is named with what was last seen of it.
RUNS = [
    pytest.param(1, ("scheduler", "recorder"), id="scheduler+recorder"),
    pytest.param(2, ("subtask", "user", "world"), id="subtask+user+world"),
    pytest.param(3, ("task",), id="task"),
]


@pytest.mark.parametrize(("number", "victims"), RUNS)
def test_killed_peers_lose_no_task_and_never_run_two_subtasks(number, victims, tmp_path):
    print(f"chaos seed {SEED} (OPPORTUNE_CHAOS_SEED={SEED} repeats the draws)")
    deployment = chaos_deployment(load_deployment(CHAOS), tmp_path)
    result = run_once(deployment, victims, number=number, seed=SEED, limit_s=150)
    report(result)  # pytest shows it (and the peers' last lines) when the test fails
    assert result.failure is None, result.failure
    for kill in result.kills:
        assert kill.at_s is not None, f"{kill.peer} was never killed: {kill.describe()}"
        assert kill.back_after_s is not None, f"{kill.peer} was not running again: {kill.describe()}"
    verdict = result.verdict
    assert verdict is not None
    # the mission really ran: most requests accepted, some of them done
    assert len(verdict.accepted) >= result.scenario_requests // 2, verdict.summary()
    assert verdict.outcomes.get("done", 0) >= 1, verdict.summary()
    assert verdict.ok, "\n".join(map(str, verdict.findings))
    assert result.missing == [], result.missing  # every submission heard, or explained by the world's restart
    if "recorder" in victims:  # the killed recorder's file is cut but readable; its successor wrote another
        assert len(result.recordings) >= 2 and not any("unreadable" in r for r in result.recordings), (
            result.recordings
        )
    assert not result.undecodable, result.undecodable  # every peer's message fits its type
    assert result.repeated == 0, (
        f"{result.repeated} requests submitted twice (a restarted world started over?)"
    )
