"""Quotas: how many tasks not done one owner, or one client, may hold in a robot's pool.

Without them one client's burst fills the pool (``max_active_tasks``) and every other user is
refused ``pool_full`` until the burst is done.  With ``quota_per_owner`` (the person a task is
for) and ``quota_per_client`` (who submitted it: a certificate's common name under the secure
profile, the dashboard's caller, else the client's own name), a request beyond its quota is
refused ``quota_full``, the detail saying whose quota it is and how large, and the rest of the
pool stays open to the others.  Set per task layer in the deployment file
(``[peers.task] quota_per_owner = 20``); 0 is no quota (the default).  Counted on the pool, so
a restarted task layer counts what its journal holds.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from opportune.schemas.common import Error
from opportune.schemas.task import Task

from .held import ACTIVE, Held


@dataclass(frozen=True)
class Quotas:
    per_owner: int = 0  # tasks not done one owner may hold (0: no quota)
    per_client: int = 0  # tasks not done one client may hold (0: no quota)


NO_QUOTAS = Quotas()


def quota_error(quotas: Quotas, task: Task, held: Iterable[Held]) -> Error | None:
    """``quota_full`` naming whose quota ``task`` would pass, or None."""
    if not quotas.per_owner and not quotas.per_client:
        return None
    active = ((h.task.request.owner, h.task.client) for h in held if h.state in ACTIVE)
    return over_quota(quotas, task.request.owner, task.client, active, "on this robot")


def over_quota(quotas: Quotas, owner: str, client: str | None, active: Iterable[tuple[str, str | None]],
               place: str) -> Error | None:  # fmt: skip
    """``quota_full`` when ``owner`` or ``client`` already holds its quota of ``active`` (the
    (owner, client) of each task not done ``place``), or None."""
    owners = clients = 0
    for held_owner, held_client in active:
        owners += held_owner == owner
        clients += client is not None and held_client == client
    if quotas.per_client and client is not None and clients >= quotas.per_client:
        return Error(code="quota_full", where="task.client",
                     detail=f"client {client!r} already holds {clients} tasks not done {place} "
                     f"(its quota is {quotas.per_client}): try again when one is done")  # fmt: skip
    if quotas.per_owner and owners >= quotas.per_owner:
        return Error(code="quota_full", where="task.request.owner",
                     detail=f"owner {owner!r} already holds {owners} tasks not done {place} "
                     f"(the quota is {quotas.per_owner}): try again when one is done")  # fmt: skip
    return None
