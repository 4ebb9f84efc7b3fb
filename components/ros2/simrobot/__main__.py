"""The simulated ROS 2 robot alone, with no Opportune around it: a Nav2 robot of someone else's.

    python -m opportune.components.ros2.simrobot --start Home --speed-mps 0.5 [--wall-time]

It runs its node (ROS 2 only, no Zenoh) until Ctrl-C or SIGTERM, for trying
``opportune up ros2`` against a robot it did not start (docs/ros2.md).
"""

from __future__ import annotations

import argparse
import sys

from opportune.components.runtime.signals import stop_on_signals

from .peer import SimRobot, SimRobotConfig


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m opportune.components.ros2.simrobot",
                                     description="a simulated ROS 2 robot on Nav2's public interfaces")  # fmt: skip
    parser.add_argument("--map", default="office")
    parser.add_argument("--poses", default="office", help="the map's pose table (a built-in name or a path)")
    parser.add_argument("--start", default="Home", help="the location it stands at first")
    parser.add_argument("--speed-mps", type=float, default=0.5)
    parser.add_argument("--namespace", default="")
    parser.add_argument("--wall-time", action="store_true", help="drive on wall time, not /clock (use_sim_time)")
    args = parser.parse_args(argv)
    try:
        config = SimRobotConfig(robot="standalone", name="rosbot", map=args.map, poses=args.poses,
                                start=args.start, speed_mps=args.speed_mps, namespace=args.namespace,
                                use_sim_time=not args.wall_time)  # fmt: skip
        robot = SimRobot(config)
    except ValueError as exc:
        print(f"simrobot: {exc}", file=sys.stderr)
        return 2
    stop = stop_on_signals()
    print("simulated ROS 2 robot up; Ctrl-C stops it", flush=True)
    try:
        stop.wait()
    finally:
        robot.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
