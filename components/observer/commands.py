"""``opportune observe``: a live terminal view of a running deployment (read-only)."""

from __future__ import annotations

import argparse
import logging
import sys

from opportune.components.launcher.arguments import count, positive_seconds

log = logging.getLogger("opportune.observe")


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from opportune.components.launcher.clients import client_options

    o = sub.add_parser(
        "observe",
        help="a live view of a running deployment's pool, schedule and robot (read-only)",
        epilog="examples:\n  opportune observe\n  opportune observe --once --json\n"
        "  opportune observe --robot r1 --connect tcp/10.0.0.5:7460",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    how = o.add_mutually_exclusive_group()
    how.add_argument("--frames", type=count(1), metavar="N", help="stop after N frames (default: until Ctrl-C)")
    how.add_argument(
        "--once",
        action="store_true",
        help="one frame, once the pool, schedule and state are known (or after --wait)",
    )
    o.add_argument(
        "--interval", type=positive_seconds, default=0.5, metavar="S", help="at most one frame every S s (default 0.5)"
    )
    o.add_argument(
        "--wait",
        type=positive_seconds,
        default=10.0,
        metavar="S",
        help="give up after S s with nothing heard, exit 3 (default 10)",
    )
    o.add_argument(
        "--no-snapshot",
        action="store_true",
        help="start from nothing instead of one snapshot of the task layer: only what is published",
    )
    # the observer's own identity under a security profile: the role that may read the pool, schedule and state
    client_options(o, identity="observer")
    o.set_defaults(run=_observe)


def _observe(args: argparse.Namespace) -> int:
    from opportune.components.exits import EXIT_UNREACHABLE
    from opportune.components.launcher.client import may_ask
    from opportune.components.launcher.clients import Known, client_of, target_of
    from opportune.components.runtime.signals import stop_on_signals
    from opportune.schemas import topics
    from opportune.schemas.pool import Snapshot

    from .watch import observe

    target = target_of(args)
    first, day = None, target.day
    # Under the secure profile (the peers know us by our certificate) an identity the topic table
    # does not let ask srv/pool (the observer may; a plain client may not) is refused by the
    # peers' rules, which answer nothing: it would wait the whole query timeout (10 s) for a
    # snapshot and then say "nothing serves it: is the deployment running?".
    snapshot = not args.no_snapshot
    if snapshot and not may_ask(target.profile, args.identity, topics.POOL_SERVICE):
        log.info("no snapshot: under a security profile the %s identity may not ask for the pool (%s); "
                 "starting from what is published", args.identity, topics.POOL_SERVICE.pattern)  # fmt: skip
        snapshot = False
    if snapshot or day is None:
        with client_of(target, args) as client:
            if snapshot:  # what there is now, so an idle deployment shows its pool at once
                snap = client.snapshot()
                if isinstance(snap, Snapshot):
                    first = snap
                else:
                    log.info("no snapshot (%s): starting from what is published", snap)
            if day is None:  # no state file: the deployment's launcher tells its day (srv/clock)
                day = Known(target, client).day
    code = observe(
        target.robot,
        target.connect,
        sys.stdout,
        stop_on_signals(),
        frames=args.frames,
        once=args.once,
        interval_s=args.interval,
        wait_s=args.wait,
        profile=target.profile,
        credentials=target.credentials or "",
        identity=args.identity,
        day=day,
        first=first,
        json_lines=args.json,
    )
    if code:
        print(
            f"observe: nothing heard from robot {target.robot!r} at {' '.join(target.connect)} within "
            f"{args.wait:g} s: is the deployment running?",
            file=sys.stderr,
        )
        return EXIT_UNREACHABLE
    return code
