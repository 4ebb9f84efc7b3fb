"""What the windows and dependencies force, before any solving.

From each subtask's window we derive bounds on its start and end (``ES``,
``LS``, ``EE``, ``LE``), counting the least travel any predecessor could
need.  Then orders are forced: j cannot come anywhere before i when j's
earliest end is already past i's latest start; a dependency forces its
order too.  Forced orders are closed transitively and feed back into the
bounds (i before j: j starts no sooner than i's earliest end), until nothing
changes.  The formulation then leaves out every arc and every order variable
that these facts exclude, and sizes each big-M from the bounds.

This is the largest single gain over the slides' formulation: on office
pools most orders are forced.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from opportune.components.runtime.clock import format_mission

from .problem import Problem

ORIGIN = -1


@dataclass
class Facts:
    es: list[int]  # earliest start (setting off)
    ls: list[int]  # latest start
    ee: list[int]  # earliest end
    le: list[int]  # latest end
    before: list[set[int]]  # before[i]: the subtasks i must precede (transitively closed)
    infeasible: str = ""  # why, when the facts already contradict each other
    least_in: list[int] = field(default_factory=list)  # the least travel into each subtask, from anywhere

    def forced(self, i: int, j: int) -> bool:
        return j in self.before[i]


def derive(p: Problem, rounds: int = 50) -> Facts:
    n = p.n
    tmin = least_travels_in(p)
    dur = [p.operation[j] + (p.inner(j) or 0) for j in range(n)]
    es = [max(p.wmin[j], p.origin_time) for j in range(n)]
    le = list(p.wmax)
    # a ready time delays the end, however early the robot arrives; a latest
    # service start bounds the set-off by the least travel there
    ee = [max(es[j] + dur[j] + tmin[j], p.earliest_end(j)) for j in range(n)]
    ls = [le[j] - dur[j] - tmin[j] for j in range(n)]
    for j, by in enumerate(p.serve_by):
        if by is not None:
            ls[j] = min(ls[j], by - tmin[j])
    before: list[set[int]] = [set() for _ in range(n)]
    for j in range(n):
        i = p.depends[j]
        if i is not None:
            before[i].add(j)
    facts = Facts(es, ls, ee, le, before, least_in=tmin)
    for _ in range(rounds):
        changed = _tighten(p, facts, dur, tmin)
        changed |= _force_orders(p, facts)
        if facts.infeasible or not changed:
            break
    return facts


def least_travels_in(p: Problem) -> list[int]:
    """:func:`least_travel_in` of every subtask, by location: the least travel
    into a start location from the origin or any end location."""
    ending: dict[int, int] = {}  # how many subtasks end at each location
    for j in range(p.n):
        ending[p.end_loc[j]] = ending.get(p.end_loc[j], 0) + 1
    sources = sorted({p.origin, *ending})
    # per start location, its two nearest sources: a subtask does not precede
    # itself, so its own end location counts only if another subtask ends there too
    nearest: dict[int, list[tuple[int, int]]] = {}
    for to in set(p.start_loc):
        pairs = sorted((d, a) for a in sources if (d := p.dist[a][to]) is not None)
        nearest[to] = pairs[:2]
    out = []
    for j in range(p.n):
        own = p.end_loc[j]
        alone = own != p.origin and ending[own] == 1
        d = next((d for d, a in nearest[p.start_loc[j]] if not (alone and a == own)), 0)
        out.append(d)
    return out


def least_travel_in(p: Problem, j: int) -> int:
    options = [p.travel_in(None, j)] + [p.travel_in(i, j) for i in range(p.n) if i != j]
    known = [t for t in options if t is not None]
    return min(known) if known else 0


def _tighten(p: Problem, f: Facts, dur: list[int], tmin: list[int]) -> bool:
    changed = False
    g = p.gap
    for i in range(p.n):
        for j in f.before[i]:
            # i anywhere before j: j sets off after i ends
            if f.ee[i] + g > f.es[j]:
                f.es[j] = f.ee[i] + g
                changed = True
            if f.ls[j] - g < f.le[i]:
                f.le[i] = f.ls[j] - g
                changed = True
    for j in range(p.n):
        dep, c = p.depends[j], p.cooldown[j]
        if dep is not None and c is not None:
            # e_j - e_i <= c: each end bounds the other
            if f.ee[j] - c > f.ee[dep]:
                f.ee[dep] = f.ee[j] - c
                changed = True
            if f.le[dep] + c < f.le[j]:
                f.le[j] = f.le[dep] + c
                changed = True
    for j in range(p.n):
        ee = max(f.ee[j], f.es[j] + dur[j] + tmin[j])
        ls = min(f.ls[j], f.le[j] - dur[j] - tmin[j])
        # (an end bounds no start: the model lets a subtask end later than it must)
        if (ee, ls) != (f.ee[j], f.ls[j]):
            f.ee[j], f.ls[j] = ee, ls
            changed = True
        if f.es[j] > f.ls[j] or f.ee[j] > f.le[j]:
            f.infeasible = _cannot_fit(p, f, j, dur[j], tmin[j])
            return False
    return changed


def _cannot_fit(p: Problem, f: Facts, j: int, dur: int, tmin: int) -> str:
    """Why subtask j cannot fit, in seconds and mission times (people read it as the
    reason their task was cancelled): the earliest it can end against its latest end."""
    u = p.time_unit_s

    def at(t: int) -> str:
        return f"mission {format_mission(max(0, p.to_seconds(t)))}"

    return (
        f"subtask {p.subtasks[j].id} cannot end by its latest end, {at(f.le[j])}: it can set off at "
        f"{at(f.es[j])} at the earliest, and the least travel to it ({tmin * u} s) and its work there "
        f"({dur * u} s) end at {at(f.ee[j])}"
    )


def _both_first(p: Problem, f: Facts, first: int, then: int) -> str:
    """Why ``first``, which must come before ``then``, cannot (people read it as the reason
    their task was refused): its earliest end against the latest ``then`` may set off, in
    mission times, with what put it first."""
    u = p.time_unit_s
    a, b = p.subtasks[first].id, p.subtasks[then].id

    def at(t: int) -> str:
        return f"mission {format_mission(max(0, p.to_seconds(t)))}"

    cool = p.cooldown[then]
    if p.depends[then] == first:
        why = f"{b} depends on it"
        if cool is not None:
            why += f", within a cool-down of {cool * u} s that bounds both windows"
    else:
        why = "the windows and the travel put it first"
    return (
        f"{a} must come before {b} ({why}), but cannot end before {b} must set off: {a} ends at "
        f"{at(f.ee[first])} at the earliest, {b} sets off by {at(f.ls[then])} at the latest"
    )


def _force_orders(p: Problem, f: Facts) -> bool:
    changed = False
    g = p.gap
    for i in range(p.n):
        for j in range(p.n):
            # j before i is impossible when j cannot end before i must set off
            if i != j and j not in f.before[i] and f.ee[j] + g > f.ls[i]:
                if i in f.before[j]:
                    f.infeasible = _both_first(p, f, j, i)
                    return False
                f.before[i].add(j)
                changed = True
    if changed:
        _close(f.before)
        for i in range(p.n):
            if i in f.before[i]:
                f.infeasible = f"the windows force a cycle of orders through {p.subtasks[i].id}"
                return False
    return changed


def _close(before: list[set[int]]) -> None:
    """Transitive closure (Warshall): i before k, k before j => i before j."""
    n = len(before)
    for k in range(n):
        for i in range(n):
            if k in before[i]:
                before[i] |= before[k]
