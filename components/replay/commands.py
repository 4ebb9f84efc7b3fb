"""The CLI subcommands of recordings: replay (and --check), inspect, plot.

Exit codes: 0 success; 1 ``--check`` found a decision that came out
differently, or the live peers failed during ``--replace``; 2 bad input (a
missing or damaged recording names the file and what is wrong).
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from opportune.components.launcher.arguments import (
    positive_seconds,
    robot_name,
    zenoh_endpoint,
    zenoh_listen_endpoint,
)
from opportune.components.runtime.signals import stop_on_signals

EXIT_OK, EXIT_FAILED, EXIT_INPUT = 0, 1, 2


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    r = sub.add_parser("replay", help="publish a recording onto Zenoh at its pace, or stand in for a peer")
    r.add_argument(
        "recording",
        type=recording_path,
        help="an MCAP file (a split recording: any of its files), its folder, or a deployment's name for its newest recording in the data folder (demo)",
    )
    r.add_argument(
        "--speed", type=positive_seconds, default=1.0, metavar="X", help="X times faster than recorded (default 1)"
    )
    r.add_argument(
        "--keys",
        default="",
        metavar="K,K",
        help="key expressions to replay, comma-separated (data/state is relative to the robot; default all)",
    )
    r.add_argument("--robot", type=robot_name, help="publish into this robot's namespace instead of the recorded one")
    r.add_argument(
        "--replace",
        metavar="PEER",
        help="stand in for PEER (subtask, world, ...): launch the others live, publish only its keys",
    )
    r.add_argument(
        "--deployment", help="with --replace: the deployment to launch (default: the recorded one)"
    )
    r.add_argument("--record", type=Path, metavar="FILE", help="with --replace: record the live run to FILE")
    r.add_argument("--logs", action="store_true", help="with --replace: stream the live peers' logs")
    r.add_argument(
        "--connect",
        action="append",
        default=[],
        type=zenoh_endpoint,
        metavar="ENDPOINT",
        help="where to publish; with --replace: what the live run's launcher connects to, e.g. a "
        "deployment or a dashboard listening there (repeat)",
    )
    r.add_argument(
        "--listen",
        action="append",
        default=[],
        type=zenoh_listen_endpoint,
        metavar="ENDPOINT",
        help="without --replace: default tcp/127.0.0.1:7470 (port 0: a free one)",
    )
    r.add_argument(
        "--linger",
        type=float,
        default=1.0,
        metavar="S",
        help="with --replace: run S real seconds past the recording's end (default 1)",
    )
    r.add_argument(
        "--wait-alive",
        metavar="KEY",
        help="without --replace: start once a liveliness token matching KEY is visible (a listener is ready)",
    )
    r.add_argument(
        "--check", action="store_true", help="re-run the scheduler offline on the recorded solve requests"
    )
    r.add_argument(
        "--json", action="store_true", help="with --check: one JSON object per decision, then a summary"
    )
    r.set_defaults(run=_replay)

    i = sub.add_parser("inspect", help="summarize a recording: channels, counts, tasks and how they ended")
    i.add_argument(
        "recording",
        type=recording_path,
        help="an MCAP file (a split recording: any of its files), its folder, or a deployment's name for its newest recording in the data folder (demo)",
    )
    i.add_argument(
        "--json", action="store_true", help="one JSON object per line: the recording, each channel, each task"
    )
    i.set_defaults(run=_inspect)

    p = sub.add_parser("plot", help="draw a recording's schedule as a Gantt chart (PNG)")
    p.add_argument(
        "recording",
        type=recording_path,
        help="an MCAP file (a split recording: any of its files), its folder, or a deployment's name for its newest recording in the data folder (demo)",
    )
    p.add_argument("-o", "--out", type=Path, help="the PNG to write (default: next to the recording)")
    p.add_argument("--title", default="", help="what the chart's title names (default: the deployment)")
    p.set_defaults(run=_plot)


def recording_path(reference: str) -> Path:
    """A recording: a path, or a deployment's name for its newest recording in the
    data folder (``demo``: ``<data>/recordings/demo-*.mcap``, the last one written)."""
    path = Path(reference)
    if reference.endswith(".mcap") or "/" in reference or path.exists():
        return path
    from opportune.components.runtime.datadir import recordings_dir

    folder = recordings_dir()
    named = [*folder.glob(f"{reference}-*.mcap"), *folder.glob(f"{reference}.mcap")]
    found = sorted(named, key=lambda p: p.stat().st_mtime)
    if not found:
        known = sorted({p.stem.split("-", 1)[0] for p in folder.glob("*.mcap")})
        raise argparse.ArgumentTypeError(
            f"no recording of {reference!r} in {folder} (recordings of: {', '.join(known) or 'none yet'}; "
            "or give the path of an .mcap file)"
        )
    return found[-1]


def recordings() -> list[dict[str, str]]:
    """``opportune list recordings``: the data folder's recordings, newest last."""
    from opportune.components.recorder.bounds import recordings_in
    from opportune.components.runtime.datadir import recordings_dir

    out = []
    found = recordings_in(recordings_dir().glob("*.mcap"))  # a split recording is one, its files together
    for name, files in sorted(found.items(), key=lambda kv: kv[1][-1].stat().st_mtime):
        size = sum(p.stat().st_size for p in files) // 1024
        several = f" in {len(files)} files" if len(files) > 1 else ""
        out.append({"name": name, "description": f"{size} KiB{several}, {files[0]}"})
    return out


def _inspect(args: argparse.Namespace) -> int:
    from .inspect import describe
    from .reading import read_recording

    recording = read_recording(args.recording)
    if args.json:
        import json

        from .inspect import records

        for record in records(recording):
            print(json.dumps(record))
        return EXIT_OK
    describe(recording)
    return EXIT_OK


def _plot(args: argparse.Namespace) -> int:
    try:
        from .plot import plot_recording
    except ImportError as exc:
        print(f"plot: {exc}", file=sys.stderr)
        return EXIT_INPUT
    from .reading import read_recording

    recording = read_recording(args.recording)
    if recording.problem:
        print(f"warning: {args.recording}: {recording.problem}", file=sys.stderr)
    out = args.out or recording.path.with_suffix(".png")  # beside its first file
    from matplotlib.backend_bases import FigureCanvasBase

    from opportune.components.errors import InputError
    from opportune.schemas.common import Error

    formats = FigureCanvasBase.get_supported_filetypes()
    if out.suffix.lstrip(".").lower() not in formats:  # matplotlib's ValueError was a traceback, after the reading
        raise InputError(Error(code="invalid_field", where="-o", detail=f"{str(out)[:200]!r}: a chart is written "
                               f"as {', '.join(sorted(formats))} (the file's suffix says which)"))  # fmt: skip
    plot_recording(recording, out, title=args.title)
    print(f"wrote {out}")
    return EXIT_OK


def _replay(args: argparse.Namespace) -> int:

    from .reading import read_recording

    recording = read_recording(args.recording)
    if recording.problem:
        print(f"warning: {args.recording}: {recording.problem}", file=sys.stderr)
    if args.check:
        return _check(recording, args.json)
    keys = [k.strip() for k in args.keys.split(",") if k.strip()]
    if args.replace:
        from .standin import stand_in

        return stand_in(recording, args, keys, stop_on_signals())
    return _publish(recording, args, keys, stop_on_signals())


def _check(recording: Any, json_lines: bool = False) -> int:
    import json

    from .check import check, objective_of

    def progress(k: int, n: int, d: Any) -> None:
        if json_lines:
            record = {
                "kind": "decision",
                "request_id": d.request_id,
                "solution_type": d.recorded.solution_type,
                "objective": objective_of(d.recorded),
                "now_solution_type": d.now.solution_type,
                "now_objective": objective_of(d.now),
                "same": not d.differences,
                "differences": d.differences,
            }
            print(json.dumps(record), flush=True)
            return
        verdict = "same" if not d.differences else "DIFFERENT: " + "; ".join(d.differences)
        print(
            f"  [{k}/{n}] {d.request_id}: {d.recorded.solution_type}, objective {objective_of(d.recorded)}: {verdict}",
            flush=True,
        )

    if not json_lines:
        print(f"re-solving the recorded solve requests of {recording.path}")
    decisions, problems = check(recording, progress)
    different = [d for d in decisions if d.differences]
    if json_lines:
        print(json.dumps({"kind": "summary", "decisions": len(decisions), "different": len(different),
                          "notes": problems}))  # fmt: skip
    else:
        for p in problems:
            print(f"  note: {p}")
    if not decisions:
        print("no recorded solve requests (data/solve/request): nothing to check", file=sys.stderr)
        return EXIT_INPUT
    if not json_lines:
        print(f"{len(decisions)} decisions re-made, {len(different)} different")
    return EXIT_FAILED if different else EXIT_OK


def _publish(recording: Any, args: argparse.Namespace, keys: list[str], stop: threading.Event) -> int:
    from opportune.components.runtime.session import open_session, wait_alive

    from .play import play, publisher, select

    messages = select(recording, keys, robot=args.robot)
    if not messages:
        print("nothing to replay: no recorded message matches", file=sys.stderr)
        return EXIT_INPUT
    listen = args.listen or ["tcp/127.0.0.1:7470"]
    span = (messages[-1].log_time_ns - messages[0].log_time_ns) / 1e9 / args.speed
    with open_session("peer", listen=listen, connect=args.connect) as session:
        print(
            f"replaying {len(messages)} messages over {span:.1f} s (x{args.speed:g}); listening on {', '.join(listen)}",
            flush=True,
        )
        if args.wait_alive and not wait_alive(session, args.wait_alive, 30.0):
            print(f"no liveliness token {args.wait_alive} within 30 s; nothing replayed", file=sys.stderr)
            return EXIT_FAILED
        if args.wait_alive:
            _wait_route(session, messages[0].topic)
        report = _progress(len(messages), span)
        sent = play(
            messages,
            publisher(session),
            log0_ns=messages[0].log_time_ns,
            wall0=time.time(),
            speed=args.speed,
            stop=stop.is_set,
            progress=report,
        )
    print(f"published {sent} of {len(messages)} messages")
    return EXIT_OK if sent == len(messages) else EXIT_FAILED


def _wait_route(session: Any, key: str, timeout_s: float = 5.0) -> None:
    """A token can be seen before the route to its peer's subscriber: wait for a match (or go on)."""
    pub = session.declare_publisher(key)
    deadline = time.monotonic() + timeout_s
    while not pub.matching_status and time.monotonic() < deadline:
        time.sleep(0.005)
    pub.undeclare()


def _progress(total: int, span_s: float) -> Callable[[int, Any], None]:
    """A progress line at most once a second (and at the end)."""
    t0 = time.monotonic()
    state = {"next": t0 + 1.0}

    def report(sent: int, _m: Any) -> None:
        now = time.monotonic()
        if now >= state["next"] or sent == total:
            state["next"] = now + 1.0
            print(f"  {now - t0:6.1f} / {span_s:.1f} s, {sent}/{total} messages", flush=True)

    return report


def plot_after_demo(deployment: Any, robot: str, since: float, path: Path | None = None) -> None:
    """``opportune demo``: plot the recording the demo's recorder wrote (``path``, when
    the launcher named it), print both paths."""
    from .reading import read_recording

    recorders = [p for p in deployment.file.peers if p.kind == "recorder"]
    if not recorders:
        return
    if path is None or not path.is_file():
        folder = Path(str(recorders[0].config.get("folder", "recordings")))
        stem = Path(deployment.source).stem
        named = str(recorders[0].config.get("file", ""))  # demo --recording FILE.mcap
        candidates = [Path(named)] if named else list(folder.glob(f"{stem}-{robot}-*.mcap"))
        found = [p for p in candidates if p.exists() and p.stat().st_mtime >= since - 1]
        if not found:
            print(f"no recording of this run in {folder}/", file=sys.stderr)
            return
        path = max(found, key=lambda p: p.stat().st_mtime)
    print(f"recording: {path}  (opportune inspect / replay / plot it)")
    try:
        from .plot import plot_recording
    except ImportError:
        print(f"schedule plot: none (matplotlib is not installed): pip install 'opportune[plot]', then opportune plot {path}")
        return
    # the title names the scenario the world played (the demo's own, or --scenario's)
    worlds = [p for p in deployment.file.peers if p.kind == "world"]
    scenario = Path(str(worlds[0].config.get("scenario", ""))).stem if worlds else ""
    title = f"scenario {scenario}" if scenario else ""
    out = path.with_suffix(".png")
    plot_recording(read_recording(path), out, title=title)
    print(f"schedule plot: {out}")
