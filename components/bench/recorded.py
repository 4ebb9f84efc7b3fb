"""A morning scored from its recording alone: what played on real peers
(``opportune demo --scenario FILE``) judged as ``bench policies`` judges a
morning played in process (issue 27: "scored from the recordings").

The recording has what a user of the robot sees and the task layer says:
every task's status (``data/status/*``), every decision (``data/decisions``),
every plan applied (``data/schedule``) and every command to the robot
(``data/command``).  From them :func:`played_from` builds the parts of a
:class:`~.play.Played` that :func:`score` needs: the tasks done over the
requests, the tasks the policy cancelled (an owner's cancel, a decision of
step ``""`` with no event behind it, is not the policy's), those cancelled
within 60 s of their first start, and the suspicious decisions
(mornings_suspicious.py).  No priority is recorded per task in the statuses,
so no weighted share here.

``python -m opportune.components.bench.recorded FILE.mcap ...`` prints one line a
recording and the sums.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import msgspec

from opportune.components.errors import InputError
from opportune.components.exits import EXIT_INPUT
from opportune.components.replay.reading import Recording, read_recording
from opportune.schemas.decisions import Decision
from opportune.schemas.schedule import Schedule
from opportune.schemas.status import TaskStatus

from .mornings_suspicious import Suspicious, suspicious
from .play import Played, Run

SOON_S = 60  # cancelled this soon after its first start (as play.measure counts it)


def played_from(rec: Recording) -> Played:
    """The statuses, decisions, plans and subtask starts of a recorded run."""
    out = Played(scenario=str(rec.path))
    for m in rec.messages:
        kind = m.topic.split("/data/", 1)[-1] if "/data/" in m.topic else ""
        if kind.startswith("status/"):
            out.statuses.append(msgspec.json.decode(m.data, type=TaskStatus))
        elif kind == "decisions":
            out.decisions.append(msgspec.json.decode(m.data, type=Decision))
        elif kind == "schedule":
            plan = msgspec.json.decode(m.data, type=Schedule)
            if not out.schedules or plan.entries != out.schedules[-1][1]:
                out.schedules.append((plan.computed_at_s, list(plan.entries)))
        elif kind == "command":
            cmd = m.json()
            if cmd.get("type") == "start":
                sub = cmd["subtask"]
                out.runs.append(Run(sub["id"], sub["task_id"], int(cmd["t_s"])))
    for d in out.decisions:
        if d.action == "cancel" and d.task_id and d.step == "" and not d.events:
            out.owner_cancelled.add(d.task_id)  # the owner's own cause (core.cancel)
    return out


@dataclass(frozen=True)
class Score:
    requests: int  # every task a status names, less those their owners cancelled
    done: int
    cancelled: int  # by the policy (cancelled or rejected after acceptance)
    refused: int  # rejected with no decision: the user layer refused them
    cancelled_soon: int  # cancelled within 60 s of their first start
    found: tuple[Suspicious, ...]

    @property
    def share_done(self) -> float:
        return self.done / self.requests if self.requests else 1.0


def score(p: Played) -> Score:
    final = p.final()
    decided = {d.task_id for d in p.decisions if d.task_id}
    asked = [t for t in final if t not in p.owner_cancelled]
    done = [t for t in asked if final[t].state == "done"]
    refused = [t for t in asked if final[t].state == "rejected" and t not in decided]
    cancelled = [t for t in asked if final[t].state in ("cancelled", "rejected") and t not in refused]
    first: dict[str, int] = {}
    for r in p.runs:
        first.setdefault(r.task_id, r.start_s)
    soon = [t for t in cancelled if t in first and final[t].t_s - first[t] <= SOON_S]
    return Score(len(asked), len(done), len(cancelled), len(refused), len(soon), tuple(suspicious(p)))


def main(argv: list[str]) -> int:
    """Exit 0, or 2 for no file given or a recording that does not read (said as every command says it)."""
    if not argv:
        print("usage: python -m opportune.components.bench.recorded FILE.mcap ...", file=sys.stderr)
        return EXIT_INPUT
    total = [0, 0, 0, 0, 0, 0]
    for name in argv:
        try:
            s = score(played_from(read_recording(Path(name))))
        except InputError as exc:  # not a traceback: the file and what is wrong with it
            for e in exc.errors:
                print(f"error: {e.where}: {e.detail} [{e.code}]", file=sys.stderr)
            return EXIT_INPUT
        print(f"{name}: {s.done}/{s.requests} done ({s.share_done:.3f}), {s.cancelled} cancelled by the policy, "
              f"{s.refused} refused, {s.cancelled_soon} within 60 s of starting, {len(s.found)} suspicious")  # fmt: skip
        for f in s.found:
            print(f"  {f.line()}")
        for k, v in enumerate((s.done, s.requests, s.cancelled, s.refused, s.cancelled_soon, len(s.found))):
            total[k] += v
    if len(argv) > 1:
        print(f"all: {total[0]}/{total[1]} done ({total[0] / max(1, total[1]):.3f}), {total[2]} cancelled, "
              f"{total[3]} refused, {total[4]} within 60 s of starting, {total[5]} suspicious")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
