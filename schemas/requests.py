"""The user layer's service: submit or cancel a task, and the answer."""

from __future__ import annotations

import msgspec

from .common import Error, Name, Text
from .task import TaskRequest


class Submit(msgspec.Struct, frozen=True, kw_only=True, tag="submit"):
    request: TaskRequest


class Cancel(msgspec.Struct, frozen=True, kw_only=True, tag="cancel"):
    task_id: Name
    reason: Text = ""


UserRequest = Submit | Cancel


class Accepted(msgspec.Struct, frozen=True, kw_only=True, tag="accepted"):
    task_id: Name


class Rejected(msgspec.Struct, frozen=True, kw_only=True, tag="rejected"):
    errors: list[Error]


UserReply = Accepted | Rejected
