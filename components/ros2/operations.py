"""Operations done by a ROS 2 robot's services: one ``std_srvs/srv/Trigger`` per subtask type.

The subtask layer hands down the operation of each subtask type a deployment
names (``operations_below``); the bridge's ``operations`` table says which
service does each.  A service that answers ``success`` ends the operation;
one that answers otherwise fails the subtask with its ``message``; so does a
type with no service configured, a service nobody serves, and one that gives
no answer within ``timeout_s`` of mission time.  A stopped operation's late
answer is dropped (a Trigger cannot be taken back: docs/ros2.md).

No clock and no ROS: mission time ``now`` in, what to do out.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from opportune.schemas.operations import OperationCommand, OperationResult, StartOperation


@dataclass(frozen=True)
class CallService:
    op_id: str
    operation: str
    service: str


@dataclass
class Operations:
    services: Mapping[str, str]  # subtask type -> its Trigger service
    timeout_s: float = 600.0
    pending: dict[str, tuple[StartOperation, float]] = field(default_factory=dict)  # op_id -> (op, deadline)

    def command(self, cmd: OperationCommand, now: float) -> list[CallService | OperationResult]:
        if not isinstance(cmd, StartOperation):
            self.pending.pop(cmd.op_id, None)
            return []
        service = self.services.get(cmd.operation)
        if service is None:
            known = ", ".join(sorted(self.services)) or "none"
            return [self._result(cmd.op_id, now, "failed", f"no ROS 2 service does {cmd.operation} operations "
                                 f"(the bridge's operations table has {known})")]  # fmt: skip
        self.pending[cmd.op_id] = (cmd, now + self.timeout_s)
        return [CallService(cmd.op_id, cmd.operation, service)]

    def unavailable(self, op_id: str, service: str, now: float) -> list[OperationResult]:
        if self.pending.pop(op_id, None) is None:
            return []
        return [self._result(op_id, now, "failed", f"nobody serves {service} (std_srvs/srv/Trigger) on the ROS domain")]

    def answered(self, op_id: str, success: bool, message: str, now: float) -> list[OperationResult]:
        entry = self.pending.pop(op_id, None)
        if entry is None:
            return []  # stopped, or timed out already
        if success:
            return [self._result(op_id, now, "done", message)]
        return [self._result(op_id, now, "failed", f"{self.services[entry[0].operation]} said: "
                                                   f"{message or 'failure (no message)'}")]  # fmt: skip

    def tick(self, now: float) -> list[OperationResult]:
        late = [op_id for op_id, (_, deadline) in self.pending.items() if now > deadline]
        out = []
        for op_id in late:
            op, _ = self.pending.pop(op_id)
            out.append(self._result(op_id, now, "failed", f"{self.services[op.operation]} gave no answer within "
                                    f"{self.timeout_s:g} s of mission time"))  # fmt: skip
        return out

    @staticmethod
    def _result(op_id: str, now: float, outcome: str, detail: str) -> OperationResult:
        return OperationResult(op_id=op_id, t_s=round(max(0.0, now), 3), outcome=outcome,  # type: ignore[arg-type]
                               detail=detail[:2000])  # fmt: skip
