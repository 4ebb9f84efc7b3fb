"""A layer's roles typed by their topics, on the mock link: a role's Use finds its role (the
same object or an equal one) and runs as the named one.  That mypy reports a handler of
the wrong type is tests/integration/test_typed_roles.py (it runs mypy, a process)."""

from __future__ import annotations

import pytest

from opportune.components.layer.testing import MockLayer
from opportune.layer import Layer, LayerConfig, Link, publishes, subscribes, topics
from opportune.schemas.navigation import Pose
from opportune.schemas.state import RobotState


class _Config(LayerConfig, kw_only=True, forbid_unknown_fields=True):
    ROLES = {"below_state": subscribes(topics.NAV_POSE), "up": publishes(topics.STATE)}


class _Relay(Layer):
    """Poses in, the robot at the pose's next location out: through typed roles."""

    Config = _Config

    def __init__(self, link: Link, config: _Config) -> None:
        super().__init__(link, config)
        self.up = link.upward(_Config.ROLES["up"], period_s=60.0)  # an equal Use names the same role
        link.receive(subscribes(topics.NAV_POSE), self.on_pose)

    def on_pose(self, pose: Pose, sample: object) -> None:
        self.up.offer(RobotState(robot=pose.robot, t_s=int(pose.t_s), location=pose.to_location), changed=True)


def test_a_typed_role_is_found_by_its_use_and_runs_as_the_named_one():
    with MockLayer(_Relay, {"robot": "r", "name": "relay"}) as layer:
        layer.sample("below_state", Pose(robot="r", t_s=5.0, from_location="A", to_location="B"))
        layer.run()
        (state,) = layer.published("up")
        assert isinstance(state, RobotState) and state.location == "B"
        assert layer.link.name(publishes(topics.STATE)) == "up"
        with pytest.raises(KeyError, match="no role of this layer is publish nav_pose: name the role"):
            layer.link.name(publishes(topics.NAV_POSE))
