"""The A/B runs of bench/README.md's "A bound that counts the travel between subtasks".

    python bench/results/issue28-bound/ab.py on|off bench solve --set ... --out DIR

runs ``opportune`` with the route bound (components/scheduler/route_bound.py)
on or off, whatever its default, so both sides run the same code on the same
machine."""

from __future__ import annotations

import sys

from opportune.components.cli import main
from opportune.components.scheduler import route_bound

if __name__ == "__main__":
    route_bound.ENABLED = sys.argv[1] == "on"
    sys.exit(main(sys.argv[2:]))
