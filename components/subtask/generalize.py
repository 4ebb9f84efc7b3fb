"""Generalizing the navigation layer's poses to what the task layer reads.

The task layer plans over named locations: it reads "the robot is at X".
A pose between two locations is generalized to the last location the robot
passed (what the simulated robot reports while it travels, and where an
interrupt leaves it), and to the next one once the edge is travelled to its end.
"""

from __future__ import annotations

from opportune.schemas.navigation import Pose


def location_of(pose: Pose) -> str:
    """The location the task layer is told the robot is at."""
    return pose.to_location if pose.fraction >= 1.0 else pose.from_location
