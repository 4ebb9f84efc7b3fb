"""ROS stays in the ROS modules: reading the ros2 deployment, its configs and the bridge's
module loads no rclpy and no ROS message package (checked in a fresh interpreter); the
deployment is checked as any other."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from opportune.components.ros2.config import ros2_missing

ROS = {"rclpy", "geometry_msgs", "nav_msgs", "action_msgs", "std_srvs", "visualization_msgs", "rosgraph_msgs"}

PROBE = """
import json, sys
from opportune.components.launcher.deployment import find_deployment
find_deployment("ros2")
find_deployment("ros2", demo=True)
import opportune.components.ros2.peer, opportune.components.ros2.simrobot.peer
print(json.dumps(sorted({m.split(".")[0] for m in sys.modules})))
"""


@pytest.mark.slow
@pytest.mark.skipif(ros2_missing() is not None, reason="the configs check that the ros2 extra is there")
def test_checking_the_ros2_deployment_loads_no_ros():
    done = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    loaded = set(json.loads(done.stdout.splitlines()[-1]))
    assert "opportune" in loaded and not loaded & ROS, sorted(loaded & ROS)


def test_the_ros2_deployment_is_checked_as_any_other(tmp_path):
    from opportune.components.errors import InputError
    from opportune.components.launcher.deployment import find_deployment, load_deployment

    if ros2_missing() is not None:  # without the extra, the launch stops before anything starts, saying why
        with pytest.raises(InputError, match=r"pip install 'opportune\[ros2\]'") as err:
            find_deployment("ros2")
        assert {e.code for e in err.value.errors} == {"missing_extra"}
        return
    plain = find_deployment("ros2")
    assert {p.name for p in plain.file.peers} >= {"navigation", "subtask"} and plain.file.speed == 1
    assert not any(p.name in ("rosbot", "world") for p in plain.file.peers)  # up ros2 starts no robot
    subtask = next(p for p in plain.file.peers if p.kind == "subtask")
    assert subtask.config["takeover"] is False
    demo = find_deployment("ros2", demo=True)
    assert {"rosbot", "world"} <= {p.name for p in demo.file.peers} and demo.file.speed == 60
    assert next(p for p in demo.file.peers if p.name == "navigation").config["publish_clock"] is True
    # a sped-up clock without /clock is refused, with the place
    from pathlib import Path

    body = Path(find_deployment("ros2").source).read_text().replace("speed = 1 ", "speed = 30 ")
    (tmp_path / "fast.toml").write_text(body)
    with pytest.raises(InputError) as err:
        load_deployment(tmp_path / "fast.toml")
    assert "publish_clock" in str(err.value) and "peers[1].config" in str(err.value)


def test_a_broken_pose_table_stops_the_launch_with_its_place(tmp_path):
    from pathlib import Path

    from opportune.components.domain.files import builtin
    from opportune.components.errors import InputError
    from opportune.components.launcher.deployment import find_deployment, load_deployment

    if ros2_missing() is not None:
        pytest.skip(f"the deployment names the ros2 extra's modules: {ros2_missing()}")
    table = builtin("poses/office.toml").read_text().replace("Kitchen      = { x = 0.0,     y = -30.0 }\n", "")
    (tmp_path / "poses.toml").write_text(table)
    body = Path(find_deployment("ros2").source).read_text().replace('poses = "office"', 'poses = "poses.toml"')
    (tmp_path / "robot.toml").write_text(body)
    with pytest.raises(InputError) as err:
        load_deployment(tmp_path / "robot.toml")
    (e,) = err.value.errors
    assert e.code == "missing_pose" and "Kitchen" in e.detail
    assert e.where.startswith(f"{tmp_path / 'robot.toml'}, peers[1].config.poses: {tmp_path / 'poses.toml'}")
