"""Shared test helpers: every test that solves also validates."""

from __future__ import annotations

import logging
import os
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TypeVar

import msgspec.inspect as mi
import pytest

from opportune.components.domain.building import find_map
from opportune.components.domain.pool import Pool, load_pool
from opportune.components.scheduler import plan
from opportune.schemas.map import Map
from opportune.schemas.solve import (
    GapReached,
    Optimal,
    Scheduled,
    SolveOptions,
    SolveReply,
    TimeLimitFeasible,
)
from opportune.schemas.state import RobotState
from opportune.schemas.task import Subtask

ROOT = Path(__file__).resolve().parent.parent

# Deployments that tests start with `opportune up` leave state files for clients
# to find (components/launcher/discovery.py): in a folder of this test run's own,
# never the user's, so no other run's deployments are met.  Runs outside a
# checkout write their data in a folder of this run's own too (runtime/datadir.py).
os.environ["OPPORTUNE_RUNTIME_DIR"] = tempfile.mkdtemp(prefix="opportune-test-runtime-")
os.environ["XDG_DATA_HOME"] = tempfile.mkdtemp(prefix="opportune-test-data-")
for _name in ("OPPORTUNE_CONNECT", "OPPORTUNE_ROBOT"):
    os.environ.pop(_name, None)
# Inside a checkout the data folder would be the checkout itself: tests would leave
# recordings, peer logs and journals in it, and a journal left by one run would be
# read back by the next run's deployment of the same name.  A folder of this run's own.
os.environ["OPPORTUNE_DATA_DIR"] = tempfile.mkdtemp(prefix="opportune-test-datadir-")
POOLS = ROOT / "deploy" / "pools"
T = TypeVar("T")

# The suite runs on two pytest-xdist workers (`-n auto` in pyproject.toml's addopts, with
# --dist loadgroup; the number is here; `-n 0` is one process).  The slow tests wait on real
# processes in real time (alone, the whole suite kept half of one core busy), so two of them at
# once take about half the time.  The fast tier is all computation, and two workers on this
# 2-core machine gained it nothing (110, 117 and 102 s against 84 and 108 s in one process, each
# pair back to back beside another engineer's benchmark): a run that leaves the slow tests out,
# or names only tests/unit's files, runs here, in this process, where -s and a debugger work.
SLOW_MARKS = ({"slow"}, {"slow", "ros2"}, {"slow", "browser"}, {"slow", "ros2", "browser"})


def _selects_slow_tests(markexpr: str) -> bool:
    """Whether ``-m markexpr`` keeps any test marked slow (an empty one keeps them all)."""
    if not markexpr.strip():
        return True
    try:
        from _pytest.mark.expression import Expression  # pytest's own reading of -m

        expression = Expression.compile(markexpr)
        return any(expression.evaluate(lambda name, /, marks=marks, **_: name in marks) for marks in SLOW_MARKS)
    except Exception:  # an expression this reading does not know: as if it kept them
        return True


@pytest.hookimpl(tryfirst=True)
def pytest_xdist_auto_num_workers(config: pytest.Config) -> int | None:
    if os.environ.get("PYTEST_XDIST_AUTO_NUM_WORKERS"):
        return None  # the person's own number, which pytest-xdist reads
    if not _selects_slow_tests(config.option.markexpr or "") or _only_unit_tests(config.args):
        return 0
    return 2 if len(os.sched_getaffinity(0)) >= 2 else 0


def _only_unit_tests(args: Sequence[str]) -> bool:
    """Whether the run names only tests/unit's files or folders: pure computation, which two
    workers do no faster; in this process a file's tests start at once, and -s and --pdb work."""
    unit = ROOT / "tests" / "unit"
    paths = [Path(a.split("::")[0]).resolve() for a in args if not a.startswith("-")]
    return bool(paths) and all(p == unit or unit in p.parents for p in paths)


# The tests of one group run one after another on one worker, never beside each other: the ROS 2
# ones (rclpy nodes over Fast DDS; a demo morning at 60x that a second ROS 2 robot beside it
# would slow), the browser ones (each a Chromium), and those on the installed package (whose
# fixture, a wheel in a new environment, is then built once rather than once per worker).


def worker_group(item: pytest.Item) -> str | None:
    """The xdist group ``item`` runs in, if any."""
    if item.get_closest_marker("ros2") is not None:
        return "ros2"
    if item.get_closest_marker("browser") is not None:
        return "browser"
    if "installed_venv" in getattr(item, "fixturenames", ()):
        return "installed"
    return None


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        group = worker_group(item)
        if group is not None:
            item.add_marker(pytest.mark.xdist_group(group))


# The end of pytest's own process, once its report is written: without the interpreter's
# finalization.  CPython before 3.14 ends a thread that asks for the GIL during finalization with
# pthread_exit; when C++ or Rust code on that thread's stack catches the forced unwind (the
# process holds Zenoh's, HiGHS's and others' native threads), glibc aborts the process: "FATAL:
# exception not rethrown", exit 134, once after all 1855 tests had passed.  Nothing is left to do
# at that point but flush, so the process ends there with the session's own exit status.
_SESSION: list[pytest.Session] = []


def _pytest_is_the_program() -> bool:
    """Whether this process is pytest's own (`python -m pytest`, `pytest`)."""
    main = sys.modules.get("__main__")
    spec = getattr(main, "__spec__", None)
    return (spec is not None and spec.name in ("pytest", "pytest.__main__")) or Path(sys.argv[0]).name in (
        "pytest",
        "py.test",
    )


def pytest_sessionstart(session: pytest.Session) -> None:
    _SESSION.append(session)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config: pytest.Config) -> None:
    if sys.version_info >= (3, 14) or hasattr(config, "workerinput") or not _SESSION:
        return  # a newer interpreter hangs such threads instead; an xdist worker ends as xdist says
    if not _pytest_is_the_program():
        return  # pytest.main() inside someone's program: theirs to end
    sys.stdout.flush()
    sys.stderr.flush()
    logging.shutdown()
    os._exit(int(_SESSION[-1].exitstatus))


def until(
    what: str,
    condition: Callable[[], T],
    timeout_s: float = 30.0,
    *,
    every_s: float = 0.05,
    failed: Callable[[], object] = lambda: None,
    seen: Callable[[], object] = lambda: "",
    give_up: bool = False,
) -> T:
    """Poll ``condition`` until it gives a true value, and return that value.

    The test fails, naming ``what``, at once when ``failed()`` gives a reason
    (a peer's failure, a process that exited), or when ``timeout_s`` passes
    first, showing ``seen()`` (what the test has heard so far).  With
    ``give_up`` the last (false) value is returned at the deadline instead,
    for a wait the test's own assertions then judge.  Every test waits with
    this, never with a sleep of its own: readiness is signalled, results are
    polled."""
    deadline = time.monotonic() + timeout_s
    while True:
        result = condition()
        if result:
            return result
        reason = failed()
        assert not reason, f"{what}: {reason}"
        if time.monotonic() >= deadline:
            if give_up:
                return result
            shown = seen()
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}" + (f"; {shown}" if shown else ""))
        time.sleep(every_s)


def solve_valid(
    subtasks: Sequence[Subtask],
    building: Map,
    state: RobotState,
    now_s: int = 0,
    options: SolveOptions | None = None,
    completed: Mapping[str, int] | None = None,
) -> SolveReply:
    """Solve, and fail the test if the independent validator finds any fault."""
    from opportune.components.verify.validator import validate_reply

    options = options or SolveOptions()
    reply = plan(subtasks, building, state, now_s, options, completed)
    if isinstance(reply, Scheduled) and reply.entries:
        violations = validate_reply(
            subtasks, building, state, now_s, reply, transition_s=options.transition_s, completed=completed
        )
        assert violations == [], f"the validator rejects the solver's schedule: {violations}"
    return reply


def scheduled(reply: SolveReply) -> Optimal | GapReached | TimeLimitFeasible:
    """The reply, a schedule; fails the test, saying the outcome, when the reply has none."""
    assert isinstance(reply, Optimal | GapReached | TimeLimitFeasible), f"no schedule: {reply.solution_type} ({reply.detail})"
    return reply


def solve_pool(pool: Pool, options: SolveOptions | None = None) -> SolveReply:
    return solve_valid(pool.subtasks, pool.map, pool.state, pool.now_s, options or pool.options)


@pytest.fixture(scope="session")
def office() -> Map:
    return find_map("office")


@pytest.fixture(scope="session")
def coffee() -> Pool:
    return load_pool(POOLS / "coffee.toml")


def close_and_show(launch) -> None:
    """Stop a test's deployment and print every peer's output (pytest shows it when the test fails)."""
    codes = launch.close()
    for peer in launch.peers:
        print(f"----- {peer.name} (exit {codes.get(peer.name)}) -----")
        print("\n".join(peer.output))


def structs_in(info: mi.Type, seen: set[type] | None = None) -> list[mi.StructType]:
    """Every Struct type inside ``info`` (msgspec.inspect), nested ones too, each once."""
    seen = set() if seen is None else seen
    if isinstance(info, mi.Metadata):
        return structs_in(info.type, seen)
    out: list[mi.StructType] = []
    if isinstance(info, mi.StructType):
        if info.cls in seen:
            return []
        seen.add(info.cls)
        out.append(info)
        for f in info.fields:
            out += structs_in(f.type, seen)
    for attr in ("types", "item_type", "value_type", "key_type"):
        inner = getattr(info, attr, None)
        for t in inner if isinstance(inner, tuple) else [inner] if inner is not None else []:
            out += structs_in(t, seen)
    return out
