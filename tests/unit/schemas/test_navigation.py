"""The navigation wire types (schemas/navigation.py) decode strictly."""

from __future__ import annotations

import msgspec
import pytest


def test_the_wire_types_of_navigation_decode_strictly():
    from opportune.schemas.codec import DecodeError, decode
    from opportune.schemas.navigation import NavCommand, Pose

    goal = decode(b'{"type": "goal", "goal_id": "g1", "t_s": 1.5, "start": "Home", "to": "Lab"}', NavCommand)
    assert goal.to == "Lab"
    with pytest.raises(DecodeError):
        decode(b'{"robot": "r", "t_s": 0, "from_location": "A", "to_location": "B", "fraction": 1.5}', Pose)
    assert (
        msgspec.json.decode(b'{"robot":"r","t_s":0,"from_location":"A","to_location":"A"}', type=Pose).status
        == "idle"
    )
