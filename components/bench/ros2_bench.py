"""``opportune bench ros2``: the ROS 2 bridge's latency, its per-move overhead, its memory.

It runs the ``ros2`` deployment as its demo does (the bridge, the simulated
ROS 2 robot on the bridge's ``/clock``), without the demo's scenario, and
sends the robot on ``--moves`` GoTo tasks in turn over the office map; then
the same tasks on the built-in simulation (the ``demo`` deployment without
its scenario).  From a Zenoh session of its own, by the arrival time of each
message, it measures:

- **goal to first pose**: from the subtask layer's goal on ``data/nav/goal``
  to the bridge's goal sent to Nav2 (``data/ros2/sent``), to Nav2's status
  of it (``data/ros2/heard``: the robot took it, over DDS and back), and to
  the first pose that shows the robot under way (``data/nav/pose``), in ms of
  wall time;
- **per-move overhead**: each move's mission time (goal to arrival) less the
  map's travel time, which the built-in simulation takes exactly; and each
  task's mission time on both;
- **the bridge's memory and CPU**: its process's resident set (now and peak,
  /proc/<pid>/status) and CPU time (/proc/<pid>/stat) at the start and the end;
  and the simulated robot's CPU time, a share of one core over the run (a
  robot that takes most of a core stalls on a busy machine, and at x60 a
  second of stall is a minute of the mission).

The machine's load (``os.getloadavg``) and its cores are written beside the
figures; CPU time is the figure to trust on a loaded machine.  Results:
``bench/results/ros2.json`` and ``ros2.md``.  Needs the ros2 extra.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgspec

ROOMS = ["Kitchen", "Office101", "Lab", "MailRoom", "Office203", "Home", "Reception", "PrinterRoom", "CoffeeMaker"]


@dataclass
class Move:
    goal_id: str
    start: str
    to: str
    goal_at: float  # wall time when the goal was heard
    goal_t_s: float  # its mission time
    sent_at: float | None = None
    taken_at: float | None = None
    moving_at: float | None = None
    arrived_t_s: float | None = None


@dataclass
class Run:
    moves: dict[str, Move] = field(default_factory=dict)
    tasks: dict[str, tuple[int, int]] = field(default_factory=dict)  # task -> (started, ended) mission s
    process: dict[str, Any] = field(default_factory=dict)


def run(args: argparse.Namespace) -> int:
    from opportune.components.ros2.config import ros2_missing

    missing = ros2_missing()
    if missing:
        print(f"error: {missing}")
        return 2
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")  # DDS stays on this host
    os.environ.setdefault("ROS_DOMAIN_ID", str(args.domain))
    rooms = [ROOMS[k % len(ROOMS)] for k in range(args.moves)]
    load = os.getloadavg()
    print(f"bench ros2: {args.moves} GoTo tasks at x{args.speed:g}, ROS domain {os.environ['ROS_DOMAIN_ID']}; "
          f"load {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores")  # fmt: skip
    ros2 = _run("ros2", rooms, args)
    sim = _run("demo", rooms, args)
    result = _result(ros2, sim, args, load)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "ros2.json").write_text(json.dumps(result, indent=2) + "\n")
    (args.out / "ros2.md").write_text(_markdown(result))
    print(_markdown(result))
    print(f"wrote {args.out / 'ros2.json'} and {args.out / 'ros2.md'}")
    return 0 if result["ros2"]["tasks_done"] == args.moves else 1


def _deployment(name: str, speed: float) -> Any:
    from opportune.components.launcher.deployment import find_deployment

    d = find_deployment(name, demo=True)
    # no scenario (the bench sends its own tasks), no recorder (a bench's traffic is not worth a file)
    peers = [p for p in d.file.peers if p.kind not in ("world", "recorder")]
    return msgspec.structs.replace(d, file=msgspec.structs.replace(d.file, peers=peers, speed=speed, record=False))


def _run(name: str, rooms: list[str], args: argparse.Namespace) -> Run:
    from opportune.components.launcher.client import Client
    from opportune.components.launcher.launch import Launch
    from opportune.components.runtime.collect import Collector
    from opportune.schemas import topics

    out = Run()
    watched = (topics.NAV_GOAL, topics.NAV_POSE, topics.ROS2_SENT, topics.ROS2_HEARD, topics.STATUS)
    with Launch(_deployment(name, args.speed), robot=f"bench-ros2-{name}-{os.getpid()}", port=0, echo=None) as launch:
        assert launch.session is not None and launch.clock is not None
        bridge = next((p for p in launch.peers if p.name == "navigation"), None)
        robot = next((p for p in launch.peers if p.name == "rosbot"), None)
        wall0 = time.monotonic()
        if bridge is not None:
            out.process["start"] = _process(bridge.process.pid)
        if robot is not None:
            out.process["robot_start"] = _process(robot.process.pid)
        with Collector(launch.session, launch.keys, watched) as heard, Client(launch.robot, [launch.endpoint]) as client:
            for k, room in enumerate(rooms):
                task = _submit(client, launch.clock.now_s(), room)
                deadline = time.monotonic() + args.timeout
                done = None
                while done is None and time.monotonic() < deadline:
                    for h in heard.take(0.05):
                        done = _note(out, h, task) or done
                    failure = launch.check()
                    if failure:
                        raise SystemExit(f"error: {failure}")
                print(f"  {name}: task {k + 1}/{len(rooms)} to {room}: {done or 'NOT over in time'}")
        if bridge is not None:
            out.process["end"] = _process(bridge.process.pid)
        if robot is not None:
            out.process["robot_end"] = _process(robot.process.pid)
        out.process["wall_s"] = time.monotonic() - wall0
    return out


def _submit(client: Any, now: int, room: str) -> str:
    from opportune.schemas.requests import Accepted
    from opportune.schemas.task import TaskRequest

    reply = client.submit(TaskRequest(type="GoTo", owner="Bench", earliest_start_s=now, latest_end_s=now + 5000,
                                      priority=5, params={"room": room}))  # fmt: skip
    if not isinstance(reply, Accepted):
        raise SystemExit(f"error: the task was not accepted: {reply}")
    return reply.task_id


def _note(out: Run, h: Any, task: str) -> str | None:
    """One message heard; the task's final state once it is over."""
    from opportune.schemas import topics
    from opportune.schemas.navigation import NavGoal
    from opportune.schemas.ros2 import Ros2Goal, Ros2GoalStatus

    topic, wall = h.topic, h.wall
    value = h.message()
    if topic is topics.NAV_GOAL and isinstance(value, NavGoal) and value.goal_id not in out.moves:
        out.moves[value.goal_id] = Move(value.goal_id, value.start, value.to, wall, value.t_s)
    elif topic is topics.ROS2_SENT and isinstance(value, Ros2Goal):
        move = out.moves.get(value.goal_id)
        if move is not None and move.sent_at is None:
            move.sent_at = wall
    elif topic is topics.ROS2_HEARD and isinstance(value, Ros2GoalStatus) and value.goal_id:
        move = out.moves.get(value.goal_id)
        if move is not None and move.taken_at is None and value.status in ("ACCEPTED", "EXECUTING"):
            move.taken_at = wall
    elif topic is topics.NAV_POSE and value.goal_id in out.moves:
        move = out.moves[value.goal_id]
        if move.moving_at is None and value.status == "moving" and value.fraction > 0:
            move.moving_at = wall
        if value.status == "arrived" and move.arrived_t_s is None:
            move.arrived_t_s = value.t_s
    elif topic is topics.STATUS and value.task_id == task:
        if value.state == "running":
            out.tasks[task] = (value.t_s, out.tasks.get(task, (0, 0))[1])
        if value.state in ("done", "cancelled"):
            out.tasks[task] = (out.tasks.get(task, (value.t_s, 0))[0], value.t_s)
            return value.state
    return None


def _process(pid: int) -> dict[str, float]:
    """The process's resident memory (now, peak) in MiB and its CPU time in seconds."""
    status = Path(f"/proc/{pid}/status").read_text()
    fields = {}
    for line in status.splitlines():
        name, _, value = line.partition(":")
        if value.split():
            fields[name] = value.split()[0]
    stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    ticks = os.sysconf("SC_CLK_TCK")
    return {
        "rss_mib": round(int(fields.get("VmRSS", 0)) / 1024, 1),
        "peak_rss_mib": round(int(fields.get("VmHWM", 0)) / 1024, 1),
        "threads": int(fields.get("Threads", 0)),
        "cpu_s": round((int(stat[11]) + int(stat[12])) / ticks, 2),
    }


def _ms(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"n": 0, "median": None, "p90": None, "max": None}
    values = sorted(values)
    return {"n": len(values), "median": round(1000 * statistics.median(values), 1),
            "p90": round(1000 * values[int(0.9 * (len(values) - 1))], 1), "max": round(1000 * values[-1], 1)}  # fmt: skip


def _result(ros2: Run, sim: Run, args: argparse.Namespace, load: tuple[float, float, float]) -> dict[str, Any]:
    from opportune.components.domain.building import find_map
    from opportune.components.domain.travel import TravelMap

    travel = TravelMap(find_map("office"))
    overhead = []
    for m in ros2.moves.values():
        if m.arrived_t_s is not None:
            overhead.append(m.arrived_t_s - m.goal_t_s - (travel.d(m.start, m.to) or 0))
    durations = {name: [end - start for start, end in run.tasks.values()] for name, run in (("ros2", ros2), ("sim", sim))}
    per_task = [a - b for a, b in zip(durations["ros2"], durations["sim"], strict=False)]
    after = os.getloadavg()
    start, end = ros2.process.get("start", {}), ros2.process.get("end", {})
    robot_cpu_s = ros2.process.get("robot_end", {}).get("cpu_s", 0) - ros2.process.get("robot_start", {}).get("cpu_s", 0)
    return {
        "machine": {"cores": os.cpu_count(), "load_before": [round(x, 2) for x in load],
                    "load_after": [round(x, 2) for x in after]},  # fmt: skip
        "speed": args.speed,
        "moves": args.moves,
        "ros2": {
            "tasks_done": sum(1 for _, e in ros2.tasks.values() if e),
            "goal_to_sent_ms": _ms([m.sent_at - m.goal_at for m in ros2.moves.values() if m.sent_at]),
            "goal_to_taken_ms": _ms([m.taken_at - m.goal_at for m in ros2.moves.values() if m.taken_at]),
            "goal_to_first_pose_ms": _ms([m.moving_at - m.goal_at for m in ros2.moves.values() if m.moving_at]),
            "move_overhead_mission_s": _stats(overhead),
            "move_overhead_wall_ms": _stats([1000 * x / args.speed for x in overhead]),
            "bridge": {"start": start, "end": end,
                       "cpu_s_per_move": round((end.get("cpu_s", 0) - start.get("cpu_s", 0)) / max(1, len(ros2.moves)), 3)},  # fmt: skip
            "robot": {"cpu_s": round(robot_cpu_s, 2), "wall_s": round(ros2.process.get("wall_s", 0.0), 2),
                      "core_share": round(robot_cpu_s / max(1e-9, ros2.process.get("wall_s", 0.0)), 3)},  # fmt: skip
        },
        "task_mission_s": {"ros2": _stats(durations["ros2"]), "sim": _stats(durations["sim"]),
                           "ros2_minus_sim": _stats(per_task)},  # fmt: skip
    }


def _stats(values: Sequence[float]) -> dict[str, float | None]:
    if not values:
        return {"n": 0, "median": None, "mean": None, "max": None}
    return {"n": len(values), "median": round(statistics.median(values), 2),
            "mean": round(statistics.fmean(values), 2), "max": round(max(values), 2)}  # fmt: skip


def _markdown(r: dict[str, Any]) -> str:
    ros2, tasks, m = r["ros2"], r["task_mission_s"], r["machine"]
    b = ros2["bridge"]
    robot = ros2.get("robot", {"cpu_s": None, "wall_s": None, "core_share": 0.0})
    lines = [
        f"# bench ros2: {r['moves']} GoTo tasks at x{r['speed']:g}",
        "",
        f"Load {m['load_before']} before, {m['load_after']} after, {m['cores']} cores; the bridge and the "
        "simulated ROS 2 robot over Fast DDS on loopback (LOCALHOST), the robot on the bridge's /clock.",
        "",
        "| goal on data/nav/goal to ... (wall ms) | n | median | p90 | max |",
        "|---|---|---|---|---|",
    ]
    for key, what in (("goal_to_sent_ms", "the bridge's goal sent to Nav2"),
                      ("goal_to_taken_ms", "Nav2's status of it heard (EXECUTING)"),
                      ("goal_to_first_pose_ms", "the first pose under way, up")):  # fmt: skip
        s = ros2[key]
        lines.append(f"| {what} | {s['n']} | {s['median']} | {s['p90']} | {s['max']} |")
    o, w = ros2["move_overhead_mission_s"], ros2["move_overhead_wall_ms"]
    lines += [
        "",
        f"Per move, against the map's travel time (the built-in simulation's, exactly): median {o['median']} s, "
        f"mean {o['mean']} s, max {o['max']} s of mission time over {o['n']} moves "
        f"({w['median']} ms of wall time at x{r['speed']:g}).",
        f"Per task, mission time: ros2 median {tasks['ros2']['median']} s, built-in simulation median "
        f"{tasks['sim']['median']} s; ros2 less sim: median {tasks['ros2_minus_sim']['median']} s, "
        f"max {tasks['ros2_minus_sim']['max']} s.",
        "",
        f"The bridge's process: {b['start'].get('rss_mib')} MiB resident at the start, {b['end'].get('rss_mib')} "
        f"MiB at the end (peak {b['end'].get('peak_rss_mib')} MiB), {b['end'].get('threads')} threads; "
        f"{b['cpu_s_per_move']} s of CPU per move.",
        f"The simulated ROS 2 robot's process: {robot['cpu_s']} s of CPU in {robot['wall_s']} s of wall time "
        f"({100 * robot['core_share']:.0f} % of a core).",
        "",
    ]
    return "\n".join(lines)
