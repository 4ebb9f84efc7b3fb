"""Per move of a demo's recording: its mission time from the goal to the arrival, less the map's
travel time (what the built-in simulation takes exactly).

    python overhead.py RUN.mcap...

A goal sent again (a new route around a blocked path) counts from its last sending.
"""

from __future__ import annotations

import json
import statistics
import sys
from typing import Any

from mcap.reader import make_reader

from opportune.components.domain.building import find_map
from opportune.components.domain.travel import TravelMap


def overheads(path: str, travel: TravelMap) -> list[float]:
    goals: dict[str, dict[str, Any]] = {}
    out: list[float] = []
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            if channel.topic.endswith("data/nav/goal"):
                d = json.loads(message.data)
                if d.get("type") == "goal":
                    goals[d["goal_id"]] = d
            elif channel.topic.endswith("data/nav/pose"):
                d = json.loads(message.data)
                goal = goals.get(d.get("goal_id") or "")
                if d.get("status") == "arrived" and goal is not None and not goal.get("arrived"):
                    goal["arrived"] = True
                    out.append(d["t_s"] - goal["t_s"] - (travel.d(goal["start"], goal["to"]) or 0))
    return sorted(out)


def main() -> None:
    travel = TravelMap(find_map("office"))
    for path in sys.argv[1:]:
        over = overheads(path, travel)
        name = path.rsplit("/", 1)[-1]
        print(f"{name:14s} moves {len(over):2d} overhead median {statistics.median(over):6.1f} max {over[-1]:6.1f}")


if __name__ == "__main__":
    main()
