"""Public TSPTW benchmark instances as pools (bench/tsptw/, its README says
where each came from).

A TSPTW customer is a subtask with no operation of its own: the robot goes
to the customer, within its window; the depot is the robot's position at
time 0.  With every priority 1 the objective, the sum of the ends, is the
total completion time: the "delivery man problem with time windows" on the
sets' graphs.  (The sets' own best values are tour lengths, a different
objective: they are kept for reference, and their tours as known feasible
routes.)

Two mappings
------------
Both: one TSPTW time unit is ``scale`` scheduler units of 60 s.  The
operation of each subtask, which the model wants positive, is one unit,
taken out of the travel into it: an edge of ``d`` TSPTW units travels
``scale * d - 1`` units, so a hop costs exactly ``scale * d`` units.  The
map's shortest paths may undercut a hop (the floored distances of these
sets break the triangle inequality): the robot may pass through another
customer's place, a relaxation.  Customers at one point (distance 0; several
in Dumas' larger instances) share one location, and their hop costs the one
unit of operation; so each deadline is loosened by ``zero_hops``, the most
such hops a route can make, and ``scale`` is chosen above it: a schedule of
the pool serves each customer less than one TSPTW unit past its deadline.
A feasible route must still get back to the depot by its deadline ``b_0``,
so customer i's deadline is ``min(b_i, b_0 - D(i, 0))``; the return itself
is not modelled (the robot stays out).  Every feasible TSPTW route is a
schedule of the pool under either mapping (the tests check the best tours).

``service`` (the default): with a window on the service start (issue 28,
item 4: ``earliest_service_s``/``latest_service_s``, the robot arrives,
waits, serves), the ready time and the deadline are that window,
``scale * a_i`` and ``scale * b_i + zero_hops``; the window on the subtask
is open but for an earliest start of one unit (the robot's first hop then
costs ``scale * d`` like every other).  Exact up to the relaxations above:
the service start is ``scale`` times the TSPTW's arrival, so with every
priority 1 the objective is ``scale`` times the total completion time plus
one unit per customer.

``relaxed`` (for a scheduler without service windows: main before issue
28's item 4, the "before" tables): a subtask's earliest start bounds when
the robot *sets off*, not when it arrives, so the ready time becomes
``earliest_start = scale * a_i - the longest hop into i`` from any
predecessor j that can precede i (``a_j + d(j, i) <= b_i``): a route that
waits at j and leaves just in time still starts i after that; the deadline
is the latest end.  The end of i is not held back to ``a_i``: a relaxation.

Pure: reads text, builds schemas; no solver.
"""

from __future__ import annotations

import gzip
import random
import re
from dataclasses import dataclass
from pathlib import Path

from opportune.components.errors import InputError
from opportune.components.runtime.datadir import checkout_root
from opportune.schemas.common import Error, ErrorCode
from opportune.schemas.map import Edge, Location, Map
from opportune.schemas.schedule import ScheduledSubtask
from opportune.schemas.state import RobotState
from opportune.schemas.task import Subtask

from .generate import GeneratedPool

UNIT_S = 60  # the scheduler's default unit: one operation, the grid the pools are drawn on


def _data() -> Path:
    """Where the kept instances are: bench/tsptw/ of the clone this module is in (an editable
    install), else of the clone the working folder is in (an installed package ships no bench/,
    as CI's is run from its checkout)."""
    beside = Path(__file__).resolve().parents[2] / "bench" / "tsptw"
    if beside.is_dir():
        return beside
    root = checkout_root()
    return root / "bench" / "tsptw" if root is not None and (root / "bench" / "tsptw").is_dir() else beside


DATA = _data()
FAMILIES = ("dumas", "gendreau", "ohlmann", "silva")  # the instances kept: a few per size (``all``)
# Every instance of the two sets issue 28 names (Dumas n 20-200, Gendreau n 20-100): asked by name only
FULL = ("dumas-full", "gendreau-full")
MAPPINGS = ("service", "relaxed")


class TsptwError(InputError):
    """An instance or tour file that cannot be read, or a family or mapping
    that does not exist: the detail says which and where (file and line)."""

    def __init__(self, detail: str, code: ErrorCode = "unreadable_file") -> None:
        super().__init__(Error(code=code, detail=detail))


@dataclass(frozen=True)
class Instance:
    family: str  # dumas, gendreau, ohlmann, silva; dumas-full, gendreau-full
    name: str  # n20w20.001
    travel: tuple[tuple[int, ...], ...]  # node 0 is the depot
    windows: tuple[tuple[int, int], ...]  # (ready time a_i, deadline b_i), node 0 the depot's
    best_known: int | None  # the set's best tour length (its own objective), from the tour file
    tour: tuple[int, ...]  # the best known tour's customers in order (node numbers, 1..n)

    @property
    def customers(self) -> int:
        return len(self.windows) - 1


@dataclass(frozen=True)
class Conversion:
    pool: GeneratedPool
    instance: Instance
    scale: int  # scheduler units per TSPTW time unit
    zero_hops: int  # the most hops of distance 0 a route can make
    location: tuple[str, ...]  # node -> its location's name
    mapping: str = "service"

    def route(self, order: list[int] | tuple[int, ...]) -> list[ScheduledSubtask]:
        """The entries of the route visiting customers ``order`` (node numbers)
        as early as the TSPTW allows: with service windows the robot leaves
        each stop at once and waits on arrival; relaxed, it leaves each stop
        as late as its arrival allows (so each earliest start is met)."""
        d, windows, u = self.instance.travel, self.instance.windows, UNIT_S
        by_node = {int(s.id[1:]): s for s in self.pool.subtasks}
        entries = []
        prev, end = 0, 0 if self.mapping == "relaxed" else 1  # units; the service mapping's earliest start
        for node in order:
            sub = by_node[node]
            hop = max(1, self.scale * d[prev][node])
            if self.mapping == "service":
                s = end
                e = max(end + hop - 1, self.scale * windows[node][0]) + 1  # serve on arrival or at the ready time
            else:
                e = max(end + hop, self.scale * windows[node][0])
                s = max(end, e - hop)
            entries.append(
                ScheduledSubtask(subtask_id=sub.id, task_id=sub.task_id, start_s=s * u, end_s=e * u,
                                 start_location=sub.start_location, end_location=sub.end_location,
                                 priority=sub.priority)
            )  # fmt: skip
            prev, end = node, e
        return entries


def parse_instance(text: str, where: str) -> tuple[list[list[int]], list[tuple[int, int]]]:
    """An LKH-3 TSPTW file: DIMENSION, a FULL_MATRIX EDGE_WEIGHT_SECTION, a
    TIME_WINDOW_SECTION (node a b, nodes from 1, the depot first)."""
    header: dict[str, str] = {}
    numbers: list[int] = []
    windows: dict[int, tuple[int, int]] = {}
    section = None
    for k, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line == "EOF":
            continue
        if line.endswith("_SECTION"):
            section = line
            continue
        if section is None or (":" in line and not line[0].isdigit()):
            key, _, value = line.partition(":")
            header[key.strip()] = value.strip()
            section = None
            continue
        try:
            fields = [int(x) for x in line.split()]
        except ValueError:
            raise TsptwError(f"{where}:{k}: not a list of integers in {section}: {line!r}") from None
        if section == "EDGE_WEIGHT_SECTION":
            numbers.extend(fields)
        elif section == "TIME_WINDOW_SECTION":
            if len(fields) != 3:
                raise TsptwError(f"{where}:{k}: a time window is 'node ready deadline', got {line!r}")
            windows[fields[0]] = (fields[1], fields[2])
    if header.get("EDGE_WEIGHT_FORMAT", "FULL_MATRIX") != "FULL_MATRIX":
        raise TsptwError(
            f"{where}: only FULL_MATRIX edge weights are read, not {header['EDGE_WEIGHT_FORMAT']}"
        )
    try:
        n = int(header["DIMENSION"])
    except (KeyError, ValueError):
        raise TsptwError(f"{where}: no DIMENSION") from None
    if len(numbers) != n * n:
        raise TsptwError(f"{where}: {len(numbers)} edge weights for DIMENSION {n} (want {n * n})")
    if sorted(windows) != list(range(1, n + 1)):
        raise TsptwError(f"{where}: time windows for {len(windows)} nodes, want one for each of 1..{n}")
    matrix = [numbers[i * n : (i + 1) * n] for i in range(n)]
    bad = [(i, j) for i in range(n) for j in range(i) if matrix[i][j] != matrix[j][i] or matrix[i][j] < 0]
    if bad:
        i, j = bad[0]
        raise TsptwError(
            f"{where}: travel {i + 1}->{j + 1} is {matrix[i][j]}, {j + 1}->{i + 1} is {matrix[j][i]}:"
            " the map's paths go both ways, so only symmetric, non-negative instances convert"
        )
    return matrix, [windows[k] for k in range(1, n + 1)]


def parse_tour(text: str, where: str, n: int) -> list[int]:
    """An LKH-3 tour: TOUR_SECTION, node numbers from 1 (the depot first), -1."""
    _, found, rest = text.partition("TOUR_SECTION")
    if not found:
        raise TsptwError(f"{where}: no TOUR_SECTION")
    nodes = []
    for x in rest.split():
        if x in ("-1", "EOF"):
            break
        nodes.append(int(x) - 1)
    if sorted(nodes) != list(range(n)) or nodes[0] != 0:
        raise TsptwError(f"{where}: a tour visits every node 1..{n} once, starting at the depot 1")
    return nodes[1:]


def load(path: Path) -> Instance:
    """One ``<name>.tsptw.gz`` and its best tour ``<name>.<length>.tour`` beside it."""
    name = path.name.removesuffix(".tsptw.gz")
    matrix, windows = parse_instance(gzip.decompress(path.read_bytes()).decode(), str(path))
    tours = sorted(path.parent.glob(f"{name}.*.tour"))
    if len(tours) != 1:
        raise TsptwError(f"{path}: want one tour file {name}.<length>.tour beside it, found {len(tours)}")
    m = re.fullmatch(re.escape(name) + r"\.(\d+)\.tour", tours[0].name)
    tour = parse_tour(tours[0].read_text(), str(tours[0]), len(windows))
    return Instance(
        family=path.parent.name,
        name=name,
        travel=tuple(tuple(r) for r in matrix),
        windows=tuple(windows),
        best_known=int(m.group(1)) if m else None,
        tour=tuple(tour),
    )


def instances(
    families: list[str] | None = None, sizes: list[int] | None = None, root: Path = DATA
) -> list[Instance]:
    """The instances of ``families`` (default: the kept ones, :data:`FAMILIES`), smallest first."""
    if not root.is_dir():
        raise TsptwError(
            f"{root}: no TSPTW instances here (they live in a clone of the repository, bench/tsptw/)"
        )
    out = []
    for family in families or list(FAMILIES):
        if family not in FAMILIES + FULL:
            known = ", ".join(FAMILIES + FULL)
            raise TsptwError(f"unknown TSPTW family {family!r}; choose from {known}", "invalid_field")
        for path in sorted((root / family).glob("*.tsptw.gz")):
            inst = load(path)
            if sizes is None or inst.customers in sizes:
                out.append(inst)
    return sorted(out, key=lambda i: (i.customers, (FAMILIES + FULL).index(i.family), i.name))


def convert(inst: Instance, priorities: str = "ones", seed: int = 0, mapping: str = "service") -> Conversion:
    """The pool of ``inst`` (see the module's note on the mappings, ``service``
    or ``relaxed``); priorities ``ones`` (total completion time) or
    ``random`` (1-10, seeded by the instance's name and ``seed``)."""
    if priorities not in ("ones", "random"):
        raise TsptwError(f"priorities are 'ones' or 'random', not {priorities!r}", "invalid_field")
    if mapping not in MAPPINGS:
        raise TsptwError(f"the mapping is {' or '.join(MAPPINGS)}, not {mapping!r}", "invalid_field")
    d, windows = inst.travel, inst.windows
    n = len(windows)
    # customers at one point share a location (union-find over distance 0)
    root = list(range(n))

    def find(x: int) -> int:
        while root[x] != x:
            root[x] = root[root[x]]
            x = root[x]
        return x

    for i in range(n):
        for j in range(i):
            if d[i][j] == 0:
                root[find(i)] = find(j)
    groups = {find(i) for i in range(n)}
    zero_hops = n - len(groups)
    positive = [d[i][j] for i in range(n) for j in range(n) if d[i][j] > 0]
    # scale * d - 1 > 0 for every edge, and a schedule late by the zero hops stays within one TSPTW unit
    scale = max(zero_hops + 1, 1 if min(positive, default=2) >= 2 else 2)
    names = {g: ("Depot" if g == find(0) else f"P{g}") for g in groups}
    location = tuple(names[find(i)] for i in range(n))
    edges = []
    for gi in groups:
        for gj in groups:
            if gj < gi:
                travel_units = scale * d[gi][gj] - 1
                edges.append(Edge(a=names[gi], b=names[gj], travel_s=travel_units * UNIT_S))
    building = Map(
        name=f"tsptw-{inst.family}-{inst.name}",
        locations=[Location(name=names[g], kind="room") for g in sorted(groups)],
        edges=edges,
    )
    back = _to_depot(d)
    rng = random.Random(f"{inst.family}-{inst.name}-{seed}")
    subtasks = []
    for i in range(1, n):
        a, b = windows[i]
        deadline = scale * min(b, windows[0][1] - back[i]) + zero_hops
        if mapping == "service":
            window = {"earliest_start_s": UNIT_S, "latest_end_s": (deadline + 1) * UNIT_S,
                      "earliest_service_s": scale * a * UNIT_S, "latest_service_s": deadline * UNIT_S}  # fmt: skip
        else:
            preds = [j for j in range(n) if j != i and (j == 0 or windows[j][0] + d[j][i] <= b)]
            longest_hop = max(max(1, scale * d[j][i]) for j in preds)
            window = {"earliest_start_s": max(0, scale * a - longest_hop) * UNIT_S, "latest_end_s": deadline * UNIT_S}
        subtasks.append(
            Subtask(
                id=f"c{i}",
                task_id=f"c{i}",
                type="GoTo",
                owner="tsptw",
                start_location=location[i],
                end_location=location[i],
                priority=1 if priorities == "ones" else rng.randint(1, 10),
                operation_s=UNIT_S,
                **window,  # type: ignore[arg-type]
            )
        )
    pool = GeneratedPool(
        name=f"{inst.family}-{inst.name}" + ("" if priorities == "ones" else f"-p{seed}"),
        map=building,
        state=RobotState(location=location[0], t_s=0),
        now_s=0,
        subtasks=subtasks,
        requests=[],
    )
    conv = Conversion(pool, inst, scale, zero_hops, location, mapping)
    return Conversion(
        GeneratedPool(
            pool.name, pool.map, pool.state, pool.now_s, pool.subtasks, [], tuple(conv.route(inst.tour))
        ),
        inst,
        scale,
        zero_hops,
        location,
        mapping,
    )


def _to_depot(d: tuple[tuple[int, ...], ...]) -> list[int]:
    """The shortest path from each node back to the depot (Dijkstra on the
    dense matrix): a route must still get there by the depot's deadline."""
    n = len(d)
    best = [10**12] * n
    best[0] = 0
    done = [False] * n
    for _ in range(n):
        k = min((i for i in range(n) if not done[i]), key=lambda i: best[i])
        done[k] = True
        for i in range(n):
            if not done[i] and best[k] + d[i][k] < best[i]:
                best[i] = best[k] + d[i][k]
    return best
