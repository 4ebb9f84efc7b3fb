"""``opportune logs PEER``: one peer's log, from the file its launcher keeps.

``opportune up`` (and ``demo``) write each peer's output to
``<data>/recordings/<run>.logs/<peer>.log`` beside the run's recording, and
their own lines to ``launcher.log`` there.  ``logs`` shows the last lines of
the running deployment's file and follows it until Ctrl-C or until the
deployment stops; with no deployment running, the newest run's file.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections import deque
from pathlib import Path
from typing import Any

from opportune.components.errors import InputError
from opportune.components.exits import EXIT_OK
from opportune.components.runtime.datadir import recordings_dir
from opportune.components.runtime.signals import stop_on_signals
from opportune.schemas.common import Error

from .arguments import count, robot_name
from .discovery import Running, Unreachable, resolve


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    g = sub.add_parser(
        "logs",
        help="show and follow one peer's log of a running deployment (or of the last run)",
        epilog="examples:\n  opportune logs task\n  opportune logs scheduler --lines 100 --no-follow\n"
        "  opportune logs            # which peers have logs",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    g.add_argument("peer", nargs="?", help="the peer's name: task, scheduler, user, ... (default: list them)")
    g.add_argument(
        "-n", "--lines", type=count(0), default=20, metavar="N", help="the last N lines first (default 20)"
    )
    g.add_argument(
        "--no-follow",
        action="store_true",
        help="print the last lines and stop, instead of following the file",
    )
    g.add_argument(
        "--deployment", metavar="NAME", help="which running deployment (default: the one running here)"
    )
    g.add_argument("--robot", type=robot_name, help="its robot namespace (default: $OPPORTUNE_ROBOT, else the running one's)")
    g.add_argument(
        "--run",
        dest="run_dir",
        type=Path,
        metavar="DIR",
        help="a run's log folder instead (<data>/recordings/<run>.logs)",
    )
    g.set_defaults(run=_logs)


def log_folder(args: argparse.Namespace) -> tuple[Path, Running | None]:
    """The folder of the logs to show, and the running deployment they belong to (if it runs)."""
    if args.run_dir is not None:
        return args.run_dir, None
    try:
        target = resolve(deployment=args.deployment, robot=args.robot)
    except Unreachable:
        target = None
    if target is not None and target.running is not None and target.running.logs:
        return Path(target.running.logs), target.running
    runs = sorted(recordings_dir().glob("*.logs"), key=lambda p: p.stat().st_mtime)
    if args.deployment:
        runs = [r for r in runs if r.name.startswith(f"{Path(args.deployment).stem}-")]
    if not runs:
        raise InputError(
            Error(
                code="no_logs",
                detail=f"no deployment is running here and {recordings_dir()} holds no run's logs",
                where="--run",
            )
        )
    return runs[-1], None


def _logs(args: argparse.Namespace) -> int:
    folder, running = log_folder(args)
    if args.peer is None:
        names = sorted(p.stem for p in folder.glob("*.log"))
        print(f"{folder}: {', '.join(names) or 'no log files'}")
        return EXIT_OK
    path = folder / f"{args.peer.replace('/', '.')}.log"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in folder.glob("*.log"))) or "none"
        raise InputError(
            Error(
                code="unknown_peer",
                detail=f"no log of {args.peer!r} in {folder} (peers: {known})",
                where="PEER",
            )
        )
    follow = not args.no_follow and running is not None
    stop = stop_on_signals()
    f = path.open(encoding="utf-8", errors="replace")
    try:
        for line in deque(f, maxlen=max(0, args.lines)):
            sys.stdout.write(line)
        sys.stdout.flush()
        while follow and not stop.is_set():
            line = f.readline()
            if line:
                sys.stdout.write(line)
                sys.stdout.flush()
                continue
            if _turned(f, path):  # the file reached its size and went to .log.1: the new one
                f.close()
                f = path.open(encoding="utf-8", errors="replace")
                continue
            if not _still_running(running):
                break
            time.sleep(0.2)
    finally:
        f.close()
    return EXIT_OK


def _turned(f: Any, path: Path) -> bool:
    """Is the file at ``path`` another one than ``f`` (a peer's log turned, processes.PeerLog)?"""
    try:
        return os.fstat(f.fileno()).st_ino != path.stat().st_ino
    except OSError:
        return False


def _still_running(running: Running | None) -> bool:
    from .discovery import running as all_running

    return running is not None and any(r.pid == running.pid for r in all_running())
