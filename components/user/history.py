"""Pure: the requests a user layer (or a fleet) refused, kept whole.

A refused request is in no pool: the task layer never held it.  What it asked for (its type,
owner, window, parameters as asked) and why it was refused (each fault's code and place) are
kept here, the most recent :data:`KEEP`, and told on ``srv/user`` (:class:`GetHistory`) to
whoever shows a deployment's tasks: ``opportune status``, the dashboard and its HTTP API.

Kept in the layer's memory: a user layer started again keeps none of those before (each was
published as its rejected status, which a recording holds).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

import msgspec

from opportune.schemas.common import Error, Name
from opportune.schemas.requests import History
from opportune.schemas.status import RejectedRequest
from opportune.schemas.task import TaskRequest

KEEP = 1000  # far above a morning's refusals; a flood of bad requests keeps only its newest


class Rejections:
    """The refused requests, oldest first, at most ``keep``."""

    def __init__(self, keep: int = KEEP) -> None:
        self._kept: deque[RejectedRequest] = deque(maxlen=keep)

    def keep(self, task_id: str | None, request: TaskRequest, errors: Sequence[Error], now: int) -> RejectedRequest:
        """Keep one; ``task_id`` is dropped when it is no id the wire can carry (an odd type's)."""
        kept = RejectedRequest(task_id=_id_or_none(task_id), t_s=now, request=request, errors=list(errors))
        self._kept.append(kept)
        return kept

    def history(self) -> History:
        return History(rejected=list(self._kept))

    def __len__(self) -> int:
        return len(self._kept)


def _id_or_none(task_id: str | None) -> str | None:
    if task_id is None:
        return None
    try:
        return str(msgspec.convert(task_id, Name))
    except msgspec.ValidationError:
        return None
