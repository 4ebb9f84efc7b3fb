"""The one place that builds Opportune's key expressions.

Everything of a robot lives under ``opportune/<robot>/``, on three branches
so that a wildcard on one never sees the others::

    opportune/<robot>/data/...   what layers publish (states up, tasks down)
    opportune/<robot>/srv/...    queryables (the user layer, the task layer, the scheduler)
    opportune/<robot>/alive/...  liveliness tokens, one per peer

The layout is documented in docs/architecture.md; layers that attach to a
running deployment subscribe to these keys and nothing else.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

ROOT = "opportune"
_CHUNK = re.compile(r"^[A-Za-z0-9_.\-]+$")


def _chunk(value: str, what: str) -> str:
    if not _CHUNK.match(value):
        raise ValueError(f"{what} {value!r} is not a valid key chunk (letters, digits, _ . -)")
    return value


@dataclass(frozen=True)
class Keys:
    """Key expressions of one robot's namespace."""

    robot: str

    def __post_init__(self) -> None:
        _chunk(self.robot, "robot name")

    @property
    def base(self) -> str:
        return f"{ROOT}/{self.robot}"

    # -- data: published samples ------------------------------------------
    def data(self) -> str:
        return f"{self.base}/data/**"

    def status(self, task_id: str = "*") -> str:
        return f"{self.base}/data/status/{task_id if task_id == '*' else _chunk(task_id, 'task id')}"

    def pool(self) -> str:
        return f"{self.base}/data/pool"

    def schedule(self) -> str:
        return f"{self.base}/data/schedule"

    def state(self) -> str:
        """Generalized robot state, published by the subtask layer upward."""
        return f"{self.base}/data/state"

    def events(self) -> str:
        return f"{self.base}/data/events"

    def decisions(self) -> str:
        return f"{self.base}/data/decisions"

    def world(self) -> str:
        """Scripted world changes (a scenario's events) for the simulated robot."""
        return f"{self.base}/data/world"

    def subtask_command(self) -> str:
        """Commands down to the subtask layer (start, interrupt)."""
        return f"{self.base}/data/command"

    def nav_goal(self) -> str:
        """Goals down to the navigation layer, under the subtask layer (NavGoal, NavStop)."""
        return f"{self.base}/data/nav/goal"

    def nav_pose(self) -> str:
        """Poses up from the navigation layer; the subtask layer generalizes them to a location."""
        return f"{self.base}/data/nav/pose"

    def solve_requests(self) -> str:
        """Each SolveRequest the task layer sends, published too: queries are not recorded."""
        return f"{self.base}/data/solve/request"

    def solve_replies(self) -> str:
        """Each SolveReply the task layer gets, published for the recorder (replay --check)."""
        return f"{self.base}/data/solve/reply"

    def user_requests(self) -> str:
        """Each request the user layer got on srv/user, published for the recorder."""
        return f"{self.base}/data/user/request"

    def user_replies(self) -> str:
        """The user layer's reply to each, in the same order."""
        return f"{self.base}/data/user/reply"

    def assignments(self) -> str:
        """A fleet layer's assignments and moves: which robot does which task, and why (docs/fleet.md)."""
        return f"{self.base}/data/assignments"

    # -- services: queryables -----------------------------------------------
    def user_service(self) -> str:
        return f"{self.base}/srv/user"

    def solve_service(self) -> str:
        return f"{self.base}/srv/solve"

    def task_service(self) -> str:
        """The task layer: the user layer hands tasks down, clients ask for a snapshot."""
        return f"{self.base}/srv/tasks"

    def clock_service(self) -> str:
        """The mission clock's epoch, from the launcher that owns it (a deployment over hosts)."""
        return f"{self.base}/srv/clock"

    # -- liveliness -----------------------------------------------------------
    def alive(self, peer: str = "*") -> str:
        return f"{self.base}/alive/{peer if peer == '*' else _chunk(peer, 'peer name')}"

    def peer_of(self, alive_key: str) -> str:
        """The peer name of a liveliness key of this robot (the last chunk)."""
        prefix = f"{self.base}/alive/"
        if not alive_key.startswith(prefix):
            raise ValueError(f"{alive_key!r} is not a liveliness key of robot {self.robot!r}")
        return alive_key[len(prefix) :]


def all_robots_data() -> str:
    return f"{ROOT}/*/data/**"
