"""Operations the subtask layer hands to the layer below (a ROS 2 robot's services).

A subtask's operation (PickUp, SayMessage, HandOverDrink, ...) is done by the
subtask layer itself, timed as the catalog says (``operation_s``), unless the
deployment names its type among the subtask layer's ``operations_below``: it
then goes down as a :class:`StartOperation` on ``data/op/goal`` and the
subtask waits for its :class:`OperationResult` on ``data/op/result``.  The ROS 2
bridge (``components/ros2``) calls a ``std_srvs/srv/Trigger`` service per
operation type; a failure, or no answer, fails the subtask with the reason.
"""

from __future__ import annotations

from typing import Literal

from .common import Name, Text, Wire
from .navigation import MissionTime


class StartOperation(Wire, frozen=True, kw_only=True, tag="start"):
    op_id: Name
    t_s: MissionTime
    subtask_id: Name
    operation: Name  # the subtask's type
    location: Name
    object: Name | None = None
    person: Name | None = None


class StopOperation(Wire, frozen=True, kw_only=True, tag="stop"):
    """The subtask was interrupted: its result, if one comes, no longer counts."""

    op_id: Name
    t_s: MissionTime


OperationCommand = StartOperation | StopOperation


class OperationResult(Wire, frozen=True, kw_only=True):
    op_id: Name
    t_s: MissionTime
    outcome: Literal["done", "failed"]
    detail: Text = ""
