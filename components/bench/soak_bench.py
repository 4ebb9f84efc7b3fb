"""``opportune bench soak --days N --robots R``: a fleet runs N days of random mornings at a high
speed, peers killed and the disk filled on the way (:mod:`.soak`).

The data folder (recordings, journals) is a small tmpfs of its own when the
machine allows it (root, ``unshare -m``: the bench starts itself again in a
private mount namespace, as tests/integration/test_full_disk.py does), so the
full disk is a real one and touches nothing else; elsewhere it is a temporary
folder on the machine's disk, and the full-disk day is skipped, saying so.
Results: ``<out>/soak-<N>d-<R>r.json``, ``.md`` and ``.png``.  Exit code 1 if a
task was lost, held twice or a reply contradicted, or the run failed.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

INSIDE = "OPPORTUNE_SOAK_TMPFS"  # set in the namespace: the tmpfs's folder and size


def why_no_tmpfs() -> str | None:
    """Why the bench cannot have a tmpfs of its own here (None: it can)."""
    for tool in ("unshare", "mount"):
        if shutil.which(tool) is None:
            return f"no {tool} command"
    if os.geteuid() != 0:
        return "not root (a tmpfs in a private mount namespace needs it)"
    probe = subprocess.run(
        ["unshare", "-m", "--propagation", "private", "sh", "-c", "mount -t tmpfs -o size=64k tmpfs /mnt"],
        capture_output=True, text=True, timeout=20,
    )  # fmt: skip
    return None if probe.returncode == 0 else f"cannot mount a tmpfs: {probe.stderr.strip()}"


def run(args: argparse.Namespace) -> int:
    if args.days < 1 or args.robots < 1 or args.speed <= 0:
        print("error: --days and --robots must be at least 1, --speed positive", file=sys.stderr)
        return 2
    inside = os.environ.get(INSIDE)
    if inside is None and not args.no_tmpfs:
        why = why_no_tmpfs()
        if why is None:
            return _in_namespace(args)
        print(f"soak: the data folder on the machine's disk, no full disk ({why})")
    return _soak(args, Path(inside.split(":")[0]) if inside else None)


def _in_namespace(args: argparse.Namespace) -> int:
    folder = Path(tempfile.mkdtemp(prefix="opportune-soak-"))
    size = f"{args.tmpfs_mib}m"
    script = f'mount -t tmpfs -o size={size} tmpfs "{folder}" && exec "$@"'
    argv = [sys.executable, "-m", "opportune.components.cli", "bench", "soak", *_argv(args)]
    env = {**os.environ, INSIDE: f"{folder}:{args.tmpfs_mib}"}
    try:
        return subprocess.run(["unshare", "-m", "--propagation", "private", "sh", "-c", script, "sh", *argv],
                              env=env).returncode  # fmt: skip
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _argv(args: argparse.Namespace) -> list[str]:
    out = ["--days", str(args.days), "--robots", str(args.robots), "--speed", str(args.speed),
           "--kills-per-day", str(args.kills_per_day), "--out", str(args.out.resolve()), "--limit", str(args.limit),
           "--tmpfs-mib", str(args.tmpfs_mib), "--sample-s", str(args.sample_s)]  # fmt: skip
    if args.seed is not None:
        out += ["--seed", str(args.seed)]
    if args.no_dashboard:
        out.append("--no-dashboard")
    if args.spare:
        out += ["--spare", args.spare]
    return out


def _soak(args: argparse.Namespace, tmpfs: Path | None) -> int:
    from .soak.plan import soak_plan
    from .soak.report import write
    from .soak.run import seed_of, soak, victims_of

    seed = seed_of(args.seed)
    spared = {p.strip() for p in args.spare.split(",") if p.strip()}
    victims = [v for v in victims_of(args.robots) if v not in spared and v.split("/")[-1] not in spared]
    plan = soak_plan(args.days, seed, victims, args.kills_per_day, full_disk=tmpfs is not None)
    print(f"soak: {args.days} days, {args.robots} robots, x{args.speed:g}, seed {seed}: "
          f"{plan.scenario.requests} requests, {len(plan.kills)} kills"
          + (f", the disk full from {plan.full_disk[0] / 3600:.1f} h to {plan.full_disk[1] / 3600:.1f} h"
             if plan.full_disk else ""), flush=True)  # fmt: skip
    with tempfile.TemporaryDirectory(prefix="soak-data-") as tmp:
        data = tmpfs / "data" if tmpfs is not None else Path(tmp)
        result = soak(plan, args.robots, args.speed, data, sample_s=args.sample_s, limit_s=args.limit,
                      dashboard=not args.no_dashboard, say=lambda t: print(t, flush=True))  # fmt: skip
        result.data_on = f"a tmpfs of {args.tmpfs_mib} MiB" if tmpfs is not None else "the machine's disk"
    load = f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at the end (a shared machine)"
    command = f"opportune bench soak --days {args.days} --robots {args.robots} --speed {args.speed:g} --seed {seed}" + (
        f" --spare {args.spare}" if args.spare else "")
    files = write(result, args.out, command, load)
    print(f"ended {result.ended or 'early'} after {result.wall_s:.0f} s: {result.accepted} accepted, "
          f"lost {len(result.lost)}, held twice {len(result.held_twice)}, contradicted {len(result.contradicted)}"
          + (f"; FAILED: {result.failure}" if result.failure else ""))  # fmt: skip
    for f in files:
        print(f"wrote {f}")
    if result.failure:
        for name, lines in result.logs.items():
            print(f"----- {name} -----")
            print("\n".join(lines[-15:]))
    bad = result.failure or result.lost or result.held_twice or result.contradicted
    return 1 if bad else 0
