"""``opportune bench cli``: how fast the command line answers a running deployment.

People script ``submit``, and a robot's own software calls the command line,
so what counts is the whole call as a shell sees it: the interpreter's
start-up, the imports, finding the deployment (its state file), the Zenoh
session, the question and its answer, closing.  For each deployment
(``--robots``: ``1`` is ``deploy/office.toml``, ``N`` above one is
``deploy/fleet.toml`` with ``N`` robots and its fleet layer, 4N+2 processes)
started as ``opportune up`` starts it (a copy with robot names of its own, in
a temporary data and runtime folder), each of

- ``opportune submit GoTo ... --no-wait`` (returns at acceptance),
- ``opportune status`` (a snapshot of the pool),
- ``opportune cancel <the task submitted>``

runs ``--runs`` times, one after another, as its own process (the installed
``opportune`` script, found beside this interpreter), and its wall time (from
the spawn to the exit) and CPU time (user + system, of the process alone) are
kept: the medians and the 90th percentiles are the figures.

Beside them, the floors: ``python -c pass`` (the interpreter with this
environment's site packages) and ``opportune --version`` (the command's own
start-up); and one probe process that goes the way ``submit`` goes, step by
step, timing each (imports, the command line parsed, the state file read,
the session opened, the answer, the session closed): what is left above the
interpreter's start-up, and where it goes.

The machine's load (1-minute average) before and after each deployment is
kept with the figures.  Results: ``<data>/bench/results/cli-<label>.json`` and
``.md`` (``--label``, default ``after``; ``before`` for a run on the code as it
was).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from opportune.components.domain.files import builtin

COMMANDS = ("submit", "status", "cancel")
# The probe: the steps of ``opportune submit --no-wait``, each timed, in a process of its own.
PROBE = r"""
import json, sys, time
t = {"spawned": float(sys.argv[1]), "started": time.time()}
import opportune.components.cli as cli
t["imported"] = time.time()
parser = cli._parser()
args = parser.parse_args(sys.argv[2:])
t["parsed"] = time.time()
from opportune.components.launcher import clients
target = clients.target_of(args)
t["found"] = time.time()
client = clients.client_of(target, args)
client.__enter__()
t["opened"] = time.time()
request = clients.request_of(args, lambda: clients.mission_now(target, client), target.day)
reply = client.submit(request)
t["answered"] = time.time()
client.__exit__(None, None, None)
t["closed"] = time.time()
print(json.dumps({"steps": t, "reply": type(reply).__name__}))
"""
STEPS = [
    ("interpreter start-up", "spawned", "started"),
    ("imports", "started", "imported"),
    ("command line parsed", "imported", "parsed"),
    ("state file read", "parsed", "found"),
    ("session opened", "found", "opened"),
    ("asked and answered", "opened", "answered"),
    ("session closed", "answered", "closed"),
    ("process exit", "closed", "exited"),
]


def opportune_command() -> list[str]:
    """The ``opportune`` script of this environment (as a shell runs it), else ``python -m opportune``."""
    script = Path(sys.executable).with_name("opportune")
    return [str(script)] if script.exists() else [sys.executable, "-m", "opportune"]


def timed(cmd: list[str], env: dict[str, str]) -> tuple[float, int, str]:
    """(wall s, exit code, its output) of one run of ``cmd``."""
    started = time.monotonic()
    process = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    out, err = process.communicate()
    return time.monotonic() - started, process.returncode, out.decode() + err.decode()


def run_many(cmd: list[str], env: dict[str, str], runs: int, check: bool = True) -> dict[str, Any]:
    """Run ``cmd`` ``runs`` times: wall and CPU medians and 90th percentiles, every run kept."""
    import resource

    walls, cpus, outputs = [], [], []
    for _ in range(runs):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        wall, code, text = timed(cmd, env)  # reaped: its CPU is in RUSAGE_CHILDREN's growth
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if check and code != 0:
            raise RuntimeError(f"{' '.join(cmd)} exited {code}: {text[-2000:]}")
        walls.append(wall)
        cpus.append((after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime))
        outputs.append(text)
    return {**summary(walls, "wall"), **summary(cpus, "cpu"), "outputs": outputs}


def summary(values: list[float], name: str) -> dict[str, Any]:
    ordered = sorted(values)
    p90 = ordered[min(len(ordered) - 1, round(0.9 * (len(ordered) - 1)))]
    return {
        f"{name}_median_s": round(statistics.median(values), 4),
        f"{name}_p90_s": round(p90, 4),
        f"{name}_s": [round(v, 4) for v in values],
    }


class Up:
    """``opportune up FILE`` as its own process; ready once it prints where it is."""

    def __init__(self, file: Path, env: dict[str, str]) -> None:
        self.process = subprocess.Popen([*opportune_command(), "-q", "up", str(file)], stdout=subprocess.PIPE,
                                        stderr=subprocess.STDOUT, text=True, env=env)  # fmt: skip
        self.lines: list[str] = []
        self.ready = threading.Event()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            self.lines.append(line.rstrip())
            if re.search(r"up: robot \S+ at \S+", line):
                self.ready.set()
        self.ready.set()

    def wait(self, timeout_s: float) -> None:
        if not self.ready.wait(timeout_s) or self.process.poll() is not None:
            self.stop()
            raise RuntimeError("the deployment did not come up:\n" + "\n".join(self.lines[-40:]))

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.send_signal(2)  # Ctrl-C, as a person stops it
            try:
                self.process.wait(timeout=60)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


def deployment_file(robots: int, folder: Path, tag: str) -> tuple[Path, str]:
    """A copy of the built-in office (one robot) or fleet (``robots``) with names of its own."""
    if robots == 1:
        text = builtin("office.toml").read_text(encoding="utf-8")
        text = text.replace('robot = "office"', f'robot = "{tag}"', 1)
        name = f"clibench-{tag}.toml"
    else:
        text = builtin("fleet.toml").read_text(encoding="utf-8")
        text = text.replace('robot = "fleet"', f'robot = "{tag}"', 1)
        text = re.sub(
            r"^names = \[[^\]]*\]", f'count = {robots}\nprefix = "{tag}-r"', text, count=1, flags=re.M
        )
        name = f"clibench-{tag}.toml"
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return path, name.removesuffix(".toml")


def measure(robots: int, runs: int, env: dict[str, str], folder: Path) -> dict[str, Any]:
    tag = f"cb{os.getpid()}x{robots}"
    file, deployment = deployment_file(robots, folder, tag)
    load_before = os.getloadavg()[0]
    up = Up(file, env)
    started = time.monotonic()
    up.wait(600)
    record: dict[str, Any] = {
        "robots": robots,
        "processes": None,
        "up_s": round(time.monotonic() - started, 1),
    }
    try:
        base = [*opportune_command()]
        where = ["--deployment", deployment]
        submit = [*base, "submit", "GoTo", "--owner", "Bench", "--param", "room=Lab", "--window", "+2h:+3h",
                  "--no-wait", *where]  # fmt: skip
        # one of each unmeasured: the deployment's first task (its first solve) is not the case measured
        warm = run_many(submit, env, 1)
        record["submit"] = run_many(submit, env, runs)
        ids = [accepted(out) for out in record["submit"]["outputs"]]
        record["status"] = run_many([*base, "status", *where], env, runs)
        run_many([*base, "cancel", accepted(warm["outputs"][0]), *where], env, 1)
        cancels = [run_many([*base, "cancel", task, *where], env, 1) for task in ids]
        record["cancel"] = {
            **summary([c["wall_s"][0] for c in cancels], "wall"),
            **summary([c["cpu_s"][0] for c in cancels], "cpu"),
            "outputs": [c["outputs"][0] for c in cancels],
        }
        record["probe"] = probe(submit[len(base) :], env, runs)
    finally:
        up.stop()
    for name in COMMANDS:
        record[name].pop("outputs", None)
    record["load_before"], record["load_after"] = load_before, os.getloadavg()[0]
    return record


def accepted(output: str) -> str:
    """The task id ``submit`` printed."""
    m = re.search(r"accepted: (\S+)", output)
    if m is None:
        raise RuntimeError(f"submit did not say it was accepted: {output[-2000:]}")
    return m.group(1)


def probe(args: list[str], env: dict[str, str], runs: int) -> dict[str, Any]:
    """The steps of ``submit --no-wait``, medians over ``runs`` probe processes."""
    steps: dict[str, list[float]] = {name: [] for name, _, _ in STEPS}
    for _ in range(runs):
        out = subprocess.run([sys.executable, "-c", PROBE, repr(time.time()), *args], capture_output=True,
                             text=True, env=env, timeout=120)  # fmt: skip
        exited = time.time()
        if out.returncode != 0:
            raise RuntimeError(f"the probe failed: {out.stderr[-2000:]}")
        t = {**json.loads(out.stdout.strip().splitlines()[-1])["steps"], "exited": exited}
        for name, a, b in STEPS:
            steps[name].append(t[b] - t[a])
    return {name: round(statistics.median(v), 4) for name, v in steps.items()}


def floors(env: dict[str, str], runs: int) -> dict[str, Any]:
    return {
        "python -c pass": run_many([sys.executable, "-c", "pass"], env, runs),
        "python -I -S -c pass": run_many([sys.executable, "-I", "-S", "-c", "pass"], env, runs),
        "opportune --version": run_many([*opportune_command(), "--version"], env, runs),
    }


def markdown(result: dict[str, Any]) -> str:
    lines = [
        f"# `opportune bench cli` ({result['label']})",
        "",
        f"{result['runs']} runs of each command, one after another, each its own process; wall time from "
        f"the spawn to the exit, CPU time of the process (user + system). {result['cpus']} cores; load "
        "(1-minute average) given per deployment. Medians, 90th percentile in brackets.",
        "",
        "| floor | wall (s) | CPU (s) |",
        "|---|---|---|",
    ]
    for name, f in result["floors"].items():
        lines.append(
            f"| `{name}` | {f['wall_median_s']:.3f} [{f['wall_p90_s']:.3f}] | {f['cpu_median_s']:.3f} |"
        )
    lines += [
        "",
        "| deployment | command | wall (s) | CPU (s) | load before, after |",
        "|---|---|---|---|---|",
    ]
    for d in result["deployments"]:
        what = "one robot (office)" if d["robots"] == 1 else f"fleet of {d['robots']}"
        for name in COMMANDS:
            c = d[name]
            lines.append(
                f"| {what} | `{name}` | {c['wall_median_s']:.3f} [{c['wall_p90_s']:.3f}] | {c['cpu_median_s']:.3f} "
                f"| {d['load_before']:.1f}, {d['load_after']:.1f} |"
            )
    lines += ["", "Where `submit --no-wait` goes (a probe process, the same steps timed; medians, s):", ""]
    lines += ["| step | " + " | ".join(f"{d['robots']} robot(s)" for d in result["deployments"]) + " |"]
    lines += ["|---|" + "---|" * len(result["deployments"])]
    for name, _, _ in STEPS:
        lines.append(
            f"| {name} | " + " | ".join(f"{d['probe'][name]:.3f}" for d in result["deployments"]) + " |"
        )
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    robots = [int(x) for x in str(args.robots).split(",") if x.strip()]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="opportune-clibench-") as tmp:
        folder = Path(tmp)
        (folder / "runtime").mkdir()
        env = {
            **os.environ,
            "OPPORTUNE_RUNTIME_DIR": str(folder / "runtime"),
            "OPPORTUNE_DATA_DIR": str(folder),
        }
        for name in ("OPPORTUNE_CONNECT", "OPPORTUNE_ROBOT"):
            env.pop(name, None)
        print(f"bench cli: load {os.getloadavg()[0]:.2f}, {os.cpu_count()} cores; floors ...", flush=True)
        result: dict[str, Any] = {
            "label": args.label,
            "runs": args.runs,
            "cpus": os.cpu_count(),
            "python": sys.version.split()[0],
            "floors": floors(env, args.runs),
            "deployments": [],
        }
        for f in result["floors"].values():
            f.pop("outputs", None)
        for n in robots:
            print(f"bench cli: {n} robot(s): starting the deployment ...", flush=True)
            d = measure(n, args.runs, env, folder)
            result["deployments"].append(d)
            print(
                f"bench cli: {n} robot(s): "
                + ", ".join(f"{c} {d[c]['wall_median_s']:.3f} s" for c in COMMANDS)
                + f" (medians; load {d['load_before']:.1f} -> {d['load_after']:.1f})",
                flush=True,
            )
        shutil.rmtree(folder / "runtime", ignore_errors=True)
    stem = out / f"cli-{args.label}"
    stem.with_suffix(".json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    stem.with_suffix(".md").write_text(markdown(result), encoding="utf-8")
    print(markdown(result))
    print(f"wrote {stem}.json and .md")
    return 0
