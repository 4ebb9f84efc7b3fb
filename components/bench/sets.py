"""The experiment sets of the slides, on pools from :mod:`.generate`.

- ``A``: 480 random pools, 32 per size 1-15, windows drawn blind (some pools
  have no schedule, some fail the checks), as the slides' set A
- ``B``: 12 solved (planted, so feasible) pools per size 1-15: 180
- ``C``: 12 random planted pools per size 8-15: 96
- ``large``: 12 planted pools per size 20, 30 and 50
- ``wide``: 12 planted pools per size 20, 30, 50, 100 and 200 (run with
  ``--class wide``: the frontier, where few orders are forced)
- ``routes``: the second generator's pools (routes.py: a route walked first,
  windows per subtask around it), 12 per size 20, 30, 50, 100 and 200, of
  class ``day`` or ``chains``
- ``tsptw``: the public TSPTW instances kept in bench/tsptw/ (tsptw.py), every
  one of the sizes asked, of the families asked (``--class``: dumas,
  gendreau, ohlmann, silva; default all, the few kept of each; or
  dumas-full, gendreau-full: every instance of those two sets)
- ``families``: the three families in one run: the first generator's wide
  pools (sizes 20, 30, 50), the second's of both classes (sizes 20, 30, 50,
  100, 200) and the TSPTW instances; 3 pools per size unless ``--per-size``

Configurations, as in the slides: 10 s with a 4.4 % gap tolerance, 10 s, 30 s.
"""

from __future__ import annotations

from dataclasses import dataclass

SETS: dict[str, tuple[list[int], int, bool]] = {
    # name: (sizes, pools per size, planted feasible)
    "A": (list(range(1, 16)), 32, False),
    "B": (list(range(1, 16)), 12, True),
    "C": (list(range(8, 16)), 12, True),
    "large": ([20, 30, 50], 12, True),
    "wide": ([20, 30, 50, 100, 200], 12, True),
    "routes": ([20, 30, 50, 100, 200], 12, True),
    "tsptw": ([20, 40, 60, 80, 100, 150, 200], 0, True),  # 0: every instance kept of each size
}
# the classes of each set's pools, and the classes run when none is asked for
GENERATED = ("office", "wide")
ROUTE_CLASSES = ("day", "chains")
DEFAULT_CLASSES: dict[str, list[str]] = {"routes": ["day", "chains"], "tsptw": ["all"]}
# set "families": (set, class, sizes) of each part, 3 pools per size unless asked
FAMILIES: list[tuple[str, str, list[int]]] = [
    ("wide", "wide", [20, 30, 50]),
    ("routes", "day", [20, 30, 50, 100, 200]),
    ("routes", "chains", [20, 30, 50, 100, 200]),
    ("tsptw", "all", [20, 40, 60, 80, 100, 150, 200]),
]
FAMILIES_PER_SIZE = 3

CONFIGS: dict[str, tuple[float, float]] = {
    # name: (time limit s, relative gap)
    "10s-4.4%": (10.0, 0.044),
    "10s": (10.0, 0.0),
    "30s": (30.0, 0.0),
    "1s": (1.0, 0.0),  # not the slides': how good a schedule is within a second
    "2s": (2.0, 0.0),  # not the slides': a schedule for 200 subtasks within 2 s
    "100s": (100.0, 0.0),  # not the slides': ten times the 10 s limit, the best a pool gets to compare with
}

# The slides' table (their solver, their machine), for reference beside ours.
SLIDES: dict[tuple[str, str], dict[str, str]] = {
    ("A", "10s-4.4%"): {
        "time_limit_no_solution": "11.0%",
        "infeasible": "0.8%",
        "check_failed": "4.4%",
        "optimal": "16.3%",
        "gap_reached": "54.0%",
        "time_limit_feasible": "13.5%",
        "found": "83.8%",
    },
    ("A", "10s"): {
        "time_limit_no_solution": "11.0%",
        "infeasible": "0.8%",
        "check_failed": "4.4%",
        "optimal": "42.7%",
        "gap_reached": "0.0%",
        "time_limit_feasible": "41.0%",
        "found": "83.8%",
    },
    ("A", "30s"): {
        "time_limit_no_solution": "8.8%",
        "infeasible": "0.8%",
        "check_failed": "4.4%",
        "optimal": "43.1%",
        "gap_reached": "0.0%",
        "time_limit_feasible": "42.9%",
        "found": "86.0%",
    },
    ("B", "10s-4.4%"): {
        "optimal": "17.8%",
        "gap_reached": "68.3%",
        "time_limit_feasible": "13.9%",
        "time": "2.14 ± 3.6",
        "quality": "611 ± 256",
    },
    ("B", "10s"): {
        "optimal": "51.1%",
        "gap_reached": "0.0%",
        "time_limit_feasible": "48.9%",
        "time": "5.07 ± 4.9",
        "quality": "596 ± 250",
    },
    ("B", "30s"): {
        "optimal": "52.2%",
        "gap_reached": "0.0%",
        "time_limit_feasible": "47.8%",
        "time": "14.7 ± 14.8",
        "quality": "590 ± 247",
    },
    ("C", "10s-4.4%"): {
        "optimal": "0.0%",
        "gap_reached": "74.0%",
        "time_limit_feasible": "26.0%",
        "time": "3.98 ± 4.1",
        "quality": "738 ± 135",
    },
    ("C", "10s"): {
        "optimal": "10.4%",
        "gap_reached": "0.0%",
        "time_limit_feasible": "89.6%",
        "time": "9.24 ± 2.5",
        "quality": "721 ± 137",
    },
    ("C", "30s"): {
        "optimal": "12.5%",
        "gap_reached": "0.0%",
        "time_limit_feasible": "87.5%",
        "time": "26.88 ± 8.6",
        "quality": "709 ± 137",
    },
}


@dataclass(frozen=True)
class Case:
    set: str
    kind: str
    size: int
    seed: int
    feasible: bool

    @property
    def name(self) -> str:
        return f"{self.kind}-{self.size}-{self.seed}{'' if self.feasible else '-blind'}"


def cases(
    set_name: str, kind: str, per_size: int | None = None, only_sizes: list[int] | None = None
) -> list[Case]:
    sizes, count, feasible = SETS[set_name]
    count = per_size or count
    if only_sizes:
        sizes = [n for n in sizes if n in only_sizes]
    # set B and C share seeds on their common sizes; A's blind pools are apart
    return [Case(set_name, kind, size, seed, feasible) for size in sizes for seed in range(count)]
