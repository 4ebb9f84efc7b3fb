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


class _Counter(Layer):
    """A worker's results handed to the main loop through a typed inbox."""

    Config = _Config

    def __init__(self, link: Link, config: _Config) -> None:
        super().__init__(link, config)
        self.counted: list[int] = []
        self.counts = link.inbox(self.on_count)

    def on_count(self, n: int) -> None:
        self.counted.append(n)


def test_an_inbox_hands_another_thread_s_items_to_the_main_loop_and_the_kind_strings_warn():
    import threading

    with MockLayer(_Counter, {"robot": "r", "name": "counter"}) as layer:
        def work() -> None:
            for n in (1, 2):
                layer.layer.counts.post(n)

        worker = threading.Thread(target=work)
        worker.start()
        worker.join()
        assert layer.layer.counted == []  # nothing runs on the worker's thread
        layer.run()
        assert layer.layer.counted == [1, 2]
        # 0.2's kinds by name still work, warned, and say what replaces them
        with pytest.warns(DeprecationWarning, match=r"Link\.on\(kind, handler\) is deprecated .* Link\.inbox"):
            layer.link.on("count", layer.layer.on_count)
        with pytest.warns(DeprecationWarning, match=r"Link\.post\(kind, item\) is deprecated .* Inbox\.post"):
            layer.link.post("count", 3)
        layer.run()
        assert layer.layer.counted == [1, 2, 3]
