"""``opportune solve``, ``check`` and ``schema`` as a user runs them: real processes, from another folder."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import pytest

from opportune.schemas.solve import Optimal
from tests.conftest import POOLS

pytestmark = pytest.mark.slow  # every test here starts processes

OPPORTUNE = [sys.executable, "-m", "opportune.components.cli"]


def run(*args: str, cwd) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*OPPORTUNE, *args], cwd=cwd, capture_output=True, text=True, timeout=120)


def test_solve_prints_the_schedule_and_exits_0(tmp_path):
    pool = tmp_path / "coffee.toml"
    shutil.copy(POOLS / "coffee.toml", pool)  # a copy elsewhere still finds the built-in map
    r = run("solve", str(pool), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "coffee.make" in r.stdout and "coffee.deliver" in r.stdout
    assert "proven optimal" in r.stdout and "objective 210" in r.stdout


def test_solve_json_is_a_solve_reply(tmp_path):
    from opportune.components.domain.pool import load_pool
    from opportune.components.verify.validator import validate_reply
    from opportune.schemas.codec import decode
    from opportune.schemas.solve import SolveReply

    r = run("solve", str(POOLS / "morning.toml"), "--json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    reply = decode(r.stdout, SolveReply)
    assert isinstance(reply, Optimal) and len(reply.entries) == 10
    pool = load_pool(POOLS / "morning.toml")
    assert validate_reply(pool.subtasks, pool.map, pool.state, pool.now_s, reply) == []


def test_no_schedule_exits_1(tmp_path):
    r = run("solve", str(POOLS / "infeasible.toml"), cwd=tmp_path)
    assert r.returncode == 1
    assert "proven infeasible" in r.stdout


def test_bad_input_exits_2_and_names_the_place(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(
        'map = "office"\n[robot]\nlocation = "Home"\n[[tasks]]\ntype = "GoTo"\nowner = "A"\nlatest_end_s = 600\nparams = { room = "Atlantis" }\n'
    )
    r = run("solve", str(bad), cwd=tmp_path)
    assert r.returncode == 2
    assert f"error: {bad}, tasks[0].params.room: unknown location 'Atlantis'" in r.stderr
    assert r.stdout == ""


def test_a_failed_check_exits_2(tmp_path):
    bad = tmp_path / "small.toml"
    bad.write_text(
        'map = "office"\n[robot]\nlocation = "Home"\n[[tasks]]\nid = "far"\ntype = "GoTo"\nowner = "A"\nlatest_end_s = 30\nparams = { room = "Lab" }\n'
    )
    for command in ("solve", "check"):
        r = run(command, str(bad), cwd=tmp_path)
        assert r.returncode == 2, command
        assert "subtask far.visit" in r.stderr and "window_too_small" in r.stderr


def test_check_passes_a_good_pool(tmp_path):
    r = run("check", str(POOLS / "coffee.toml"), "--json", cwd=tmp_path)
    assert r.returncode == 0
    assert json.loads(r.stdout) == {"ok": True, "errors": []}


def test_options_from_the_command_line(tmp_path):
    r = run(
        "solve", str(POOLS / "coffee.toml"), "--model", "paper", "--time-limit", "5", "--json", cwd=tmp_path
    )
    assert r.returncode == 0 and json.loads(r.stdout)["objective"] == 210
    r = run("solve", str(POOLS / "coffee.toml"), "--gap", "7", cwd=tmp_path)
    assert r.returncode == 2 and "error: --gap:" in r.stderr  # the option, not the options' JSON path


def test_schema_writes_every_type(tmp_path):
    r = run("schema", "--out", str(tmp_path / "json"), cwd=tmp_path)
    assert r.returncode == 0
    files = sorted(p.name for p in (tmp_path / "json").iterdir())
    assert "opportune.Schedule.json" in files and len(files) >= 12
    assert json.loads((tmp_path / "json" / "opportune.Schedule.json").read_text())["type"] == "object"
