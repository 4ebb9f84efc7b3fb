"""Clients of a running deployment: submit, cancel, status.

Each opens a short-lived Zenoh peer session that listens on nothing and
connects to the deployment's endpoint, waits until the peer it asks is
visible (its liveliness token), asks one service and closes.
"""

from __future__ import annotations

from collections.abc import Sequence

import zenoh

from opportune.components.runtime.session import open_session, wait_alive
from opportune.schemas.codec import DecodeError, decode, encode
from opportune.schemas.common import Error
from opportune.schemas.keys import Keys
from opportune.schemas.pool import Snapshot
from opportune.schemas.requests import (
    Cancel,
    GetSnapshot,
    Rejected,
    Submit,
    TaskLayerReply,
    UserReply,
)
from opportune.schemas.task import TaskRequest

JSON = "application/json"


class Client:
    def __init__(
        self,
        robot: str,
        connect: Sequence[str],
        timeout_s: float = 10.0,
        *,
        profile: str = "client",
        credentials: str = "",
        identity: str = "client",
    ) -> None:
        self.keys = Keys(robot)
        self.connect = list(connect)
        self.timeout_s = timeout_s
        # the profile, and under a security profile the folder and the identity in it (docs/security.md)
        self.profile, self.credentials, self.identity = profile, credentials, identity
        self.session: zenoh.Session | None = None

    def __enter__(self) -> Client:
        self.session = open_session(
            self.profile, connect=self.connect, credentials=self.credentials, identity=self.identity
        )
        return self

    def __exit__(self, *exc: object) -> None:
        if self.session is not None:
            self.session.close()

    def wait_for(self, peer: str) -> bool:
        assert self.session is not None
        return wait_alive(self.session, self.keys.alive(peer), self.timeout_s)

    def _get(self, key: str, payload: bytes, kind: type, peer: str) -> object:
        assert self.session is not None
        if not self.wait_for(peer):
            return Rejected(
                errors=[
                    Error(
                        code="peer_not_found",
                        detail=f"no {peer} peer is alive within {self.timeout_s:.0f} s: is the deployment running "
                        f"(robot {self.keys.robot!r}, --connect {' '.join(self.connect)})?",
                        where=self.keys.alive(peer),
                    )
                ]
            )
        for reply in self.session.get(key, payload=payload, encoding=JSON, timeout=self.timeout_s):
            if reply.ok is not None:
                try:
                    return decode(reply.ok.payload.to_bytes(), kind)
                except DecodeError as exc:
                    return Rejected(errors=[Error(code="bad_reply", detail=str(exc), where=key)])
            try:
                return Rejected(errors=[decode(reply.err.payload.to_bytes(), Error)])
            except DecodeError:
                return Rejected(
                    errors=[Error(code="error_reply", detail=reply.err.payload.to_string(), where=key)]
                )
        return Rejected(
            errors=[
                Error(
                    code="no_answer",
                    detail=f"nobody answered within {self.timeout_s:.0f} s: is the deployment running "
                    f"(robot {self.keys.robot!r}, --connect {' '.join(self.connect)})?",
                    where=key,
                )
            ]
        )

    def submit(self, request: TaskRequest) -> UserReply:
        return self._get(self.keys.user_service(), encode(Submit(request=request)), UserReply, "user")  # type: ignore[return-value]

    def cancel(self, task_id: str, reason: str = "") -> UserReply:
        return self._get(
            self.keys.user_service(), encode(Cancel(task_id=task_id, reason=reason)), UserReply, "user"
        )  # type: ignore[return-value]

    def snapshot(self) -> Snapshot | Rejected:
        reply = self._get(self.keys.task_service(), encode(GetSnapshot()), TaskLayerReply, "task")
        if isinstance(reply, Snapshot | Rejected):
            return reply
        return Rejected(errors=[Error(code="bad_reply", detail=f"unexpected {type(reply).__name__}")])
