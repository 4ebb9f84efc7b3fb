"""Hostile files (issue 14), through the ``opportune`` command: each refused with exit code 2 and an error that
names the file and the place, printing nothing of what it read, hanging on nothing."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from opportune.schemas.solve import CheckFailed

pytestmark = pytest.mark.slow  # every test here starts processes

OPPORTUNE = [sys.executable, "-m", "opportune.components.cli"]


SECRET = "root:x:0:0:do-not-print-me:/root:/bin/bash"


POOL_HEAD = '[robot]\nlocation = "Home"\n'


def run(*args: str, cwd: Path, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*OPPORTUNE, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout)


def _secret_file(tmp_path: Path) -> Path:
    secret = tmp_path / "etc" / "passwd"
    secret.parent.mkdir()
    secret.write_text(SECRET + "\n")
    return secret


def test_deeply_nested_arrays_exit_2_with_the_place(tmp_path):
    pool = tmp_path / "deep.toml"
    pool.write_text(POOL_HEAD + "description = " + "[" * 5000 + "]" * 5000 + "\n")
    r = run("check", str(pool), cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and "RecursionError" not in r.stderr
    assert f"error: {pool}, line 3" in r.stderr and "nested" in r.stderr, r.stderr


def test_a_pool_file_linked_to_dev_zero_is_refused_at_once(tmp_path):
    if not Path("/dev/zero").exists():
        pytest.skip("no /dev/zero here")
    pool = tmp_path / "zero.toml"
    pool.symlink_to("/dev/zero")
    r = run("check", str(pool), cwd=tmp_path, timeout=30)  # before: read forever
    assert r.returncode == 2, r.stderr
    assert f"error: {pool}: " in r.stderr and "not a regular file" in r.stderr


def test_a_huge_pool_file_is_read_no_further_than_the_cap(tmp_path):
    pool = tmp_path / "huge.toml"
    with pool.open("wb") as f:
        f.truncate(512 * 1024 * 1024)  # sparse: half a gigabyte of NULs on no disk
    r = run("check", str(pool), cwd=tmp_path, timeout=30)
    assert r.returncode == 2, r.stderr
    assert "file_too_large" in r.stderr and str(pool) in r.stderr


def test_a_deployment_naming_a_non_config_as_zenoh_exits_2_printing_nothing_of_it(tmp_path):
    _secret_file(tmp_path)
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    for target in ["../../etc/passwd", *(["../../../../../../../../etc/passwd"] if Path("/etc/passwd").exists() else [])]:
        deployment = work / "dep.toml"
        deployment.write_text(f'robot = "hostile-{os.getpid()}"\nzenoh = "{target}"\n[[peers]]\nname = "scheduler"\nkind = "scheduler"\n')
        r = run("up", str(deployment), "--port", "0", cwd=work)
        out = r.stdout + r.stderr
        assert r.returncode == 2, out
        assert "invalid_zenoh_config" in out and "Traceback" not in out, out
        assert "root:" not in out and "do-not-print-me" not in out, out
        assert f"{deployment}, zenoh" in out, out


def test_map_names_the_field_and_keeps_an_absolute_path_as_given(tmp_path):
    secret = _secret_file(tmp_path)
    pool = tmp_path / "pool.toml"
    pool.write_text(f'map = "{secret}"\n' + POOL_HEAD)
    r = run("check", str(pool), cwd=tmp_path)
    assert r.returncode == 2
    assert f"error: {pool}, map: {secret}" in r.stderr, r.stderr
    assert "do-not-print-me" not in r.stderr
    if Path("/etc/passwd").exists():
        pool.write_text('map = "/etc/passwd"\n' + POOL_HEAD)
        r = run("check", str(pool), cwd=tmp_path)
        assert r.returncode == 2
        assert f"error: {pool}, map: /etc/passwd" in r.stderr, r.stderr
        assert "root:" not in r.stderr


def test_a_deployments_map_names_the_peer_field(tmp_path):
    secret = _secret_file(tmp_path)
    deployment = tmp_path / "dep.toml"
    deployment.write_text(
        f'robot = "hostile-{os.getpid()}"\n[[peers]]\nname = "task"\nkind = "task"\nconfig = {{ map = "{secret}" }}\n'
    )
    r = run("up", str(deployment), "--port", "0", cwd=tmp_path)
    out = r.stdout + r.stderr
    assert r.returncode == 2, out
    assert f"{deployment}, peers[0].config.map: {secret}" in out, out
    assert "do-not-print-me" not in out


def test_json_consumers_get_the_error_as_json_for_a_malformed_pool(tmp_path):
    import json

    from opportune.schemas.codec import decode
    from opportune.schemas.solve import SolveReply

    pool = tmp_path / "bad.toml"
    pool.write_text(POOL_HEAD + "[[tasks]]\ntype = 42\n")
    r = run("solve", str(pool), "--json", cwd=tmp_path)
    assert r.returncode == 2
    reply = decode(r.stdout, SolveReply)
    assert isinstance(reply, CheckFailed) and reply.errors[0].code == "invalid_field"
    assert str(pool) in reply.errors[0].where
    assert "error:" in r.stderr  # people still read it on stderr
    r = run("check", str(pool), "--json", cwd=tmp_path)
    assert r.returncode == 2
    answer = json.loads(r.stdout)
    assert answer["ok"] is False and answer["errors"][0]["code"] == "invalid_field"
    r = run("solve", str(tmp_path / "missing.toml"), "--json", cwd=tmp_path)
    assert r.returncode == 2 and decode(r.stdout, SolveReply).errors[0].code == "file_not_found"
