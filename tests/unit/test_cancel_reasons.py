"""A task the robot cannot reach in time is cancelled with a reason a person can read:
the seconds of travel and work, and the mission times, never the solver's units."""

from __future__ import annotations

import re

from opportune.components.domain.building import find_map
from opportune.components.domain.catalog import find_catalog
from opportune.components.scheduler.solve import solve_request
from opportune.components.subtask.robot import SimRobot
from opportune.components.task.core import TaskLayer
from opportune.components.user.core import Faults, UserLayer
from opportune.schemas.solve import SolveOptions
from opportune.schemas.task import TaskRequest


def test_a_goto_too_far_for_its_window_is_cancelled_saying_the_travel_and_the_times():
    office = find_map("office")
    user, task = UserLayer(find_catalog(), office), TaskLayer(office, "r", SolveOptions(time_limit_s=2))
    now = 639
    task.on_state(SimRobot(office, "r", "Home").state(now), now)
    # a minute to get from Home to the Lab, which is further than that
    _, made = user.new_task(TaskRequest(type="GoTo", owner="Ann", earliest_start_s=now, latest_end_s=now + 60,
                                        params={"room": "Lab"}), now)  # fmt: skip
    assert not isinstance(made, Faults)
    task.add(made, now)
    for k in range(5):
        out = task.step(now + k)
        if out.solve is not None:
            task.on_solve_reply(solve_request(out.solve), now + k)
    held = task.pool.kept.tasks[made.id]
    assert held.state == "cancelled"
    reason = held.reason
    assert "cannot end by its latest end, mission 11:39" in reason, reason
    assert re.search(r"the least travel to it \(\d+ s\) and its work there \(\d+ s\) end at mission \d+:\d\d", reason)
    assert "lowest priority" in reason  # the failure policy's own words follow
