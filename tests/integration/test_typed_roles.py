"""A layer's roles typed by their topics: a handler or value of the wrong type is a mypy error.

Two small layers are written to files and mypy is run on them with the
project's settings, as .ci/typecheck runs it: one whose handlers and values
fit its roles' topics (no error), and one that receives poses with a handler
of robot states, publishes a pose where a state goes, answers solves with a
task layer's reply, offers the wrong state upward and posts a string to an inbox
of counts.  mypy must name each of those lines, and only them."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT

COMMON = '''
import zenoh

from opportune.layer import Layer, LayerConfig, Link, answers, publishes, subscribes, topics
from opportune.schemas.navigation import Pose
from opportune.schemas.requests import TaskLayerReply
from opportune.schemas.solve import SolveReply, SolveRequest
from opportune.schemas.state import RobotState

POSES = subscribes(topics.NAV_POSE)
UP = publishes(topics.STATE)
SOLVE = answers(topics.SOLVE_SERVICE)


class Config(LayerConfig, kw_only=True, forbid_unknown_fields=True):
    ROLES = {"below_state": POSES, "up": UP, "above": SOLVE}
'''

FITTING = COMMON + '''

class Fits(Layer):
    def __init__(self, link: Link, config: Config) -> None:
        super().__init__(link, config)
        link.receive(POSES, self.on_pose)
        link.answer(SOLVE, self.on_solve)
        self.up = link.upward(UP, period_s=1.0)
        self.counts = link.inbox(self.on_count)

    def on_count(self, n: int) -> None:
        pass

    def on_pose(self, pose: Pose, sample: zenoh.Sample) -> None:
        self.counts.post(1)
        self.link.publish(UP, RobotState(robot=pose.robot, t_s=int(pose.t_s), location=pose.to_location))
        self.up.offer(RobotState(robot=pose.robot, t_s=int(pose.t_s), location=pose.to_location))

    def on_solve(self, request: SolveRequest, query: zenoh.Query) -> SolveReply | None:
        return None
'''

MISTYPED = COMMON + '''

class Mistyped(Layer):
    def __init__(self, link: Link, config: Config) -> None:
        super().__init__(link, config)
        link.receive(POSES, self.on_state)  # MISTYPED: a handler of states on a role of poses
        link.answer(SOLVE, self.on_solve)  # MISTYPED: a task layer's reply to a solve
        self.up = link.upward(UP, period_s=1.0)
        self.counts = link.inbox(self.on_count)

    def on_count(self, n: int) -> None:
        pass

    def on_state(self, state: RobotState, sample: zenoh.Sample) -> None:
        pose = Pose(robot="r", t_s=0.0, from_location="A", to_location="B")
        self.counts.post("one")  # MISTYPED: a string posted to a handler of counts
        self.link.publish(UP, pose)  # MISTYPED: a pose where the robot's state goes
        self.up.offer(pose)  # MISTYPED: the same, upward

    def on_solve(self, request: SolveRequest, query: zenoh.Query) -> TaskLayerReply | None:
        return None
'''


def mypy(tmp_path: Path, files: dict[str, str]) -> str:
    """mypy's report on ``files``, checked as .ci/typecheck checks the package."""
    tree = tmp_path / "tree"
    (tree / "opportune").mkdir(parents=True)
    for folder in ("components", "schemas", "deploy"):
        (tree / "opportune" / folder).symlink_to(ROOT / folder)
    (tree / "opportune" / "layer.py").symlink_to(ROOT / "components" / "entry" / "layer.py")
    for name, text in files.items():
        (tree / name).write_text(text)
    run = subprocess.run(
        [sys.executable, "-m", "mypy", "--config-file", str(ROOT / "pyproject.toml"), "--follow-imports=silent",
         "--cache-dir", str(tmp_path / "cache"), *files],
        cwd=tree, capture_output=True, text=True, timeout=600, env={**os.environ, "MYPYPATH": ""},
    )  # fmt: skip
    return run.stdout + run.stderr


@pytest.mark.slow
def test_mypy_finds_each_handler_and_value_of_the_wrong_type_and_nothing_in_a_layer_that_fits(tmp_path):
    report = mypy(tmp_path, {"fits.py": FITTING, "mistyped.py": MISTYPED})
    errors = [line for line in report.splitlines() if ": error:" in line]
    assert not [e for e in errors if e.startswith("fits.py")], report
    flagged = {int(m.group(1)) for e in errors if (m := re.match(r"mistyped\.py:(\d+): error", e))}
    meant = {n for n, line in enumerate(MISTYPED.splitlines(), 1) if "# MISTYPED" in line}
    assert len(meant) == 5 and flagged == meant, report
    assert 'incompatible type "Pose"; expected "RobotState"' in report, report
