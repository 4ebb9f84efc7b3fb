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
try:
    parser = cli._parser(only_clients=True)
except TypeError:  # a tree from before the client commands were built alone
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


class Side:
    """One install of Opportune whose command line is timed: its ``opportune`` script and its python."""

    def __init__(self, label: str, python: Path) -> None:
        self.label, self.python = label, python
        script = python.with_name("opportune")
        self.command = [str(script)] if script.exists() else [str(python), "-m", "opportune"]


def installed(label: str, tree: Path, folder: Path) -> Side:
    """``tree`` built as a wheel and installed (not editable, compiled as pip installs it) into a
    virtual environment of its own that takes this environment's dependencies."""
    import sysconfig

    wheels, venv = folder / f"wheel-{label}", folder / f"venv-{label}"
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(tree)],
                           capture_output=True, text=True, timeout=600)  # fmt: skip
    found = list(wheels.glob("opportune-*.whl"))
    if built.returncode != 0 or not found:
        raise RuntimeError(f"could not build a wheel of {tree}: {built.stderr[-2000:]}")
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=300)
    python = venv / "bin" / "python"
    done = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps",
                           "--no-index", "-q", str(found[0])], capture_output=True, text=True, timeout=600)  # fmt: skip
    if done.returncode != 0:
        raise RuntimeError(f"could not install {found[0]}: {done.stderr[-2000:]}")
    site = subprocess.check_output([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                   text=True).strip()  # fmt: skip
    Path(site, "dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n", encoding="utf-8")
    return Side(label, python)


def sides_of(args: argparse.Namespace, folder: Path) -> list[Side]:
    """What is timed: this environment's command (no ``--compare``), or ``--compare REF``'s tree
    and this checkout's, both installed from wheels the same way."""
    if not args.compare:
        return [Side(args.label, Path(sys.executable))]
    root = Path(subprocess.check_output(["git", "rev-parse", "--show-toplevel"], text=True,
                                        cwd=Path(__file__).parent).strip())  # fmt: skip
    source = folder / "src-before"
    source.mkdir()
    archive = subprocess.run(
        ["git", "-C", str(root), "archive", args.compare], capture_output=True, check=True
    )
    subprocess.run(["tar", "-x", "-C", str(source)], input=archive.stdout, check=True)
    print(f"bench cli: installing {args.compare} and this checkout from wheels ...", flush=True)
    return [installed("before", source, folder), installed("after", root, folder)]


def timed(cmd: list[str], env: dict[str, str]) -> tuple[float, int, str]:
    """(wall s, exit code, its output) of one run of ``cmd``."""
    started = time.monotonic()
    process = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    out, err = process.communicate()
    return time.monotonic() - started, process.returncode, out.decode() + err.decode()


class Runs:
    """Every run of one command on one side: wall and CPU times, outputs."""

    def __init__(self) -> None:
        self.walls: list[float] = []
        self.cpus: list[float] = []
        self.outputs: list[str] = []

    def once(self, cmd: list[str], env: dict[str, str]) -> str:
        import resource

        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        wall, code, text = timed(cmd, env)  # reaped: its CPU is in RUSAGE_CHILDREN's growth
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if code != 0:
            raise RuntimeError(f"{' '.join(cmd)} exited {code}: {text[-2000:]}")
        self.walls.append(wall)
        self.cpus.append((after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime))
        self.outputs.append(text)
        return text

    def figures(self) -> dict[str, Any]:
        return {**summary(self.walls, "wall"), **summary(self.cpus, "cpu")}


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
        self.process = subprocess.Popen([*Side("up", Path(sys.executable)).command, "-q", "up", str(file)], stdout=subprocess.PIPE,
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


def measure(robots: int, runs: int, env: dict[str, str], folder: Path, sides: list[Side]) -> dict[str, Any]:
    """One deployment up; each command ``runs`` times per side, the sides taking turns (a change
    of the machine's load falls on both alike)."""
    tag = f"cb{os.getpid()}x{robots}"
    file, deployment = deployment_file(robots, folder, tag)
    load_before = os.getloadavg()[0]
    up = Up(file, env)
    started = time.monotonic()
    up.wait(600)
    record: dict[str, Any] = {"robots": robots, "up_s": round(time.monotonic() - started, 1)}
    where = ["--deployment", deployment]
    submit = ["submit", "GoTo", "--owner", "Bench", "--param", "room=Lab", "--window", "+2h:+3h", "--no-wait",
              *where]  # fmt: skip
    timed_runs = {side.label: {name: Runs() for name in COMMANDS} for side in sides}
    try:
        # one of each unmeasured: the deployment's first task (its first solve) is not the case measured
        warm = Runs()
        first = {side.label: accepted(warm.once([*side.command, *submit], env)) for side in sides}
        for side in sides:
            warm.once([*side.command, "status", *where], env)
        for _ in range(runs):
            for side in sides:
                timed_runs[side.label]["submit"].once([*side.command, *submit], env)
        for _ in range(runs):
            for side in sides:
                timed_runs[side.label]["status"].once([*side.command, "status", *where], env)
        for side in sides:
            warm.once([*side.command, "cancel", first[side.label], *where], env)
        for k in range(runs):
            for side in sides:
                task = accepted(timed_runs[side.label]["submit"].outputs[k])
                timed_runs[side.label]["cancel"].once([*side.command, "cancel", task, *where], env)
        probes = {side.label: probe(side, submit, env, runs) for side in sides}
    finally:
        up.stop()
    for side in sides:
        record[side.label] = {name: timed_runs[side.label][name].figures() for name in COMMANDS}
        record[side.label]["probe"] = probes[side.label]
    record["load_before"], record["load_after"] = load_before, os.getloadavg()[0]
    return record


def accepted(output: str) -> str:
    """The task id ``submit`` printed."""
    m = re.search(r"accepted: (\S+)", output)
    if m is None:
        raise RuntimeError(f"submit did not say it was accepted: {output[-2000:]}")
    return m.group(1)


def probe(side: Side, args: list[str], env: dict[str, str], runs: int) -> dict[str, Any]:
    """The steps of ``submit --no-wait``, medians over ``runs`` probe processes."""
    steps: dict[str, list[float]] = {name: [] for name, _, _ in STEPS}
    for _ in range(runs):
        out = subprocess.run([str(side.python), "-c", PROBE, repr(time.time()), *args], capture_output=True,
                             text=True, env=env, timeout=120)  # fmt: skip
        exited = time.time()
        if out.returncode != 0:
            raise RuntimeError(f"the probe failed: {out.stderr[-2000:]}")
        t = {**json.loads(out.stdout.strip().splitlines()[-1])["steps"], "exited": exited}
        for name, a, b in STEPS:
            steps[name].append(t[b] - t[a])
    return {name: round(statistics.median(v), 4) for name, v in steps.items()}


def floors(side: Side, env: dict[str, str], runs: int) -> dict[str, Any]:
    out = {}
    for name, cmd in (("python -c pass", [str(side.python), "-c", "pass"]),
                      ("python -I -S -c pass", [str(side.python), "-I", "-S", "-c", "pass"]),
                      ("opportune --version", [*side.command, "--version"])):  # fmt: skip
        r = Runs()
        for _ in range(runs):
            r.once(cmd, env)
        out[name] = r.figures()
    return out


def markdown(result: dict[str, Any]) -> str:
    sides = result["sides"]
    lines = [
        f"# `opportune bench cli` ({', '.join(sides)})",
        "",
        f"{result['runs']} runs of each command, one after another, each its own process"
        + (", the two installs taking turns" if len(sides) > 1 else "")
        + "; wall time from the spawn to the exit, CPU time of the process (user + system). "
        f"{result['cpus']} cores; load (1-minute average) given per deployment; "
        f"PYTHONDONTWRITEBYTECODE {'set' if result['dont_write_bytecode'] else 'unset'}. "
        "Medians, 90th percentile in brackets.",
        "",
        "| floor | " + " | ".join(f"{s}: wall (s) | {s}: CPU (s)" for s in sides) + " |",
        "|---|" + "---|---|" * len(sides),
    ]
    for name in result["floors"][sides[0]]:
        cells = []
        for side in sides:
            f = result["floors"][side][name]
            cells.append(f"{f['wall_median_s']:.3f} [{f['wall_p90_s']:.3f}] | {f['cpu_median_s']:.3f}")
        lines.append(f"| `{name}` | " + " | ".join(cells) + " |")
    lines += [
        "",
        "| deployment | command | "
        + " | ".join(f"{s}: wall (s) | {s}: CPU (s)" for s in sides)
        + " | load before, after |",
        "|---|---|" + "---|---|" * len(sides) + "---|",
    ]
    for d in result["deployments"]:
        what = "one robot (office)" if d["robots"] == 1 else f"fleet of {d['robots']}"
        for name in COMMANDS:
            cells = []
            for side in sides:
                c = d[side][name]
                cells.append(f"{c['wall_median_s']:.3f} [{c['wall_p90_s']:.3f}] | {c['cpu_median_s']:.3f}")
            lines.append(
                f"| {what} | `{name}` | "
                + " | ".join(cells)
                + f" | {d['load_before']:.1f}, {d['load_after']:.1f} |"
            )
    lines += ["", "Where `submit --no-wait` goes (a probe process, the same steps timed; medians, s):", ""]
    heads = [f"{s}, {d['robots']} robot(s)" for d in result["deployments"] for s in sides]
    lines += ["| step | " + " | ".join(heads) + " |", "|---|" + "---|" * len(heads)]
    for name, _, _ in STEPS:
        cells = [f"{d[s]['probe'][name]:.3f}" for d in result["deployments"] for s in sides]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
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
        sides = sides_of(args, folder)
        print(f"bench cli: load {os.getloadavg()[0]:.2f}, {os.cpu_count()} cores; floors ...", flush=True)
        result: dict[str, Any] = {
            "sides": [s.label for s in sides],
            "compare": args.compare,
            "runs": args.runs,
            "cpus": os.cpu_count(),
            "python": sys.version.split()[0],
            "dont_write_bytecode": bool(env.get("PYTHONDONTWRITEBYTECODE")),
            "floors": {s.label: floors(s, env, args.runs) for s in sides},
            "deployments": [],
        }
        for n in robots:
            print(f"bench cli: {n} robot(s): starting the deployment ...", flush=True)
            d = measure(n, args.runs, env, folder, sides)
            result["deployments"].append(d)
            for s in sides:
                said = ", ".join(f"{c} {d[s.label][c]['wall_median_s']:.3f} s" for c in COMMANDS)
                print(f"bench cli: {n} robot(s), {s.label}: {said} (medians; load {d['load_before']:.1f} -> "
                      f"{d['load_after']:.1f})", flush=True)  # fmt: skip
        shutil.rmtree(folder / "runtime", ignore_errors=True)
    stem = out / f"cli-{'-'.join(result['sides'])}"
    stem.with_suffix(".json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    stem.with_suffix(".md").write_text(markdown(result), encoding="utf-8")
    print(markdown(result))
    print(f"wrote {stem}.json and .md")
    return 0
