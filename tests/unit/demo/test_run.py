"""``opportune demo``: its wall-time limit follows the scenario's length, and
``--recording`` says where the recording goes (issue 19)."""

from __future__ import annotations

import msgspec

from opportune.components.demo.run import limit_for, recording_to, scenario_end_s
from opportune.components.launcher.deployment import find_deployment
from opportune.components.world.scenario import Submission, find_scenario
from opportune.schemas.task import TaskRequest


def test_the_limit_follows_the_scenario_length():
    demo = find_scenario("demo")  # windows end by 3600 s; the demo runs at 120x: 30 s of wall time
    assert scenario_end_s(demo) == 3600
    assert limit_for(demo, 120) == 180  # never under the old three minutes
    # a working day at 60x: ten hours of mission, ten minutes of wall time
    late = Submission(at_s=30000, name="late", request=TaskRequest(type="GoTo", owner="x", earliest_start_s=30000,
                                                                  latest_end_s=36000, params={"room": "Lab"}))  # fmt: skip
    day = msgspec.structs.replace(demo, events=[*demo.events, late])
    assert scenario_end_s(day) == 36000
    assert limit_for(day, 60) == 60 + 2 * 600  # twice its wall length, plus a minute to start
    assert limit_for(day, 60) > 180


def test_the_recording_goes_where_it_is_told(tmp_path):
    demo = find_deployment("demo")
    to_file = recording_to(demo, str(tmp_path / "morning.mcap"))
    (rec,) = [p for p in to_file.file.peers if p.kind == "recorder"]
    assert rec.config["file"] == str(tmp_path / "morning.mcap")
    to_folder = recording_to(demo, str(tmp_path / "runs"))
    (rec,) = [p for p in to_folder.file.peers if p.kind == "recorder"]
    assert rec.config["folder"] == str(tmp_path / "runs") and rec.config["file"] == ""
    # the other peers are as they were
    assert [p for p in to_file.file.peers if p.kind != "recorder"] == [
        p for p in demo.file.peers if p.kind != "recorder"
    ]
