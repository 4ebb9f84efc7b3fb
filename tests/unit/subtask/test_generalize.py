"""The subtask layer's generalization (components/subtask/generalize.py): a pose is the last location passed."""

from __future__ import annotations

from opportune.components.subtask.generalize import location_of
from opportune.schemas.navigation import Pose


def test_a_pose_is_generalized_to_the_last_location_passed():
    def pose(fraction: float) -> Pose:
        return Pose(robot="r", t_s=0, from_location="Corridor1", to_location="Kitchen", fraction=fraction)

    assert location_of(pose(0.0)) == "Corridor1"
    assert location_of(pose(0.99)) == "Corridor1"
    assert location_of(pose(1.0)) == "Kitchen"
