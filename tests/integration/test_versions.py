"""Peers of two releases side by side (issue 25, item 5): Opportune 0.2.0 itself (main at 7c44f9c,
built into a virtual environment of its own from a wheel, as `bench cli --compare` does) beside
this release.

- this release's command line against a 0.2.0 deployment: its submit's request id is refused by
  the old user layer, the refusal as read here names both versions, and the submit is sent again
  without it (nothing was made by the first), saying so: it keeps working;
- 0.2.0's command line against this release's deployment: its submit and its status work; once
  the pool holds a task with a request id (a field 0.2.0 does not know), 0.2.0's status refuses
  the pool naming that field (its own error: 0.2.0 knows no versions)."""

from __future__ import annotations

import re
import subprocess
from collections.abc import Iterator

import pytest

from opportune.components.bench.cli_bench import Side, installed
from tests.conftest import ROOT
from tests.integration.programs import Program, up
from tests.integration.test_cli import LAYERS, env, run  # noqa: F401  (env: a fixture)

pytestmark = pytest.mark.slow  # a wheel built and installed, deployments started

RELEASE_0_2_0 = "7c44f9cd9ef7c44bc235454d3fa91b080b7e24a2"  # main when 0.3.0 began: 0.2.0's code
GOTO = ["GoTo", "--owner", "Ann", "--param", "room=Lab", "--by", "+1h", "--no-wait"]


@pytest.fixture(scope="module")
def old(tmp_path_factory: pytest.TempPathFactory) -> Side:
    folder = tmp_path_factory.mktemp("release-0.2.0")
    source = folder / "src"
    source.mkdir()
    try:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", RELEASE_0_2_0], capture_output=True, check=True)
    except subprocess.CalledProcessError as exc:
        pytest.skip(f"0.2.0's commit is not in this checkout's history: {exc.stderr.decode()[:200]}")
    subprocess.run(["tar", "-x", "-C", str(source)], input=archive.stdout, check=True)
    return installed("0.2.0", source, folder)


def _old_run(old: Side, env: dict[str, str], *args: str) -> subprocess.CompletedProcess[str]:  # noqa: F811
    r = subprocess.run([*old.command, *args], capture_output=True, text=True, env=env, timeout=120)
    print(f"$ opportune(0.2.0) {' '.join(args)}  -> {r.returncode}\n{r.stdout}{r.stderr}")
    return r


@pytest.fixture
def old_up(old: Side, env: dict[str, str]) -> Iterator[Program]:  # noqa: F811
    deployment = Program("opportune up (0.2.0)", [*old.command, "up", str(LAYERS), "--robot", "it-v020", "--port", "0"],
                         env=env)  # fmt: skip
    try:
        deployment.wait_for(r"deployment .* up: robot it-v020 at tcp/127\.0\.0\.1:(\d+)")
        yield deployment
    finally:
        assert deployment.stop() == 0


def test_this_releases_command_line_keeps_working_against_a_0_2_0_deployment(old_up, env):  # noqa: F811
    r = run(env, "submit", *GOTO, "--request-id", "v3-client-1")
    assert r.returncode == 0, r.stdout + r.stderr
    assert re.search(r"^accepted: t1-GoTo", r.stdout, re.M), r.stdout
    assert "user layer is of Opportune 0.2.0 or earlier and knows no request id" in r.stderr
    status = run(env, "status")
    assert status.returncode == 0 and "t1-GoTo" in status.stdout  # one task: the refused submit made none
    assert "t2-" not in status.stdout
    # what the old user layer answered, as this release reads it: both versions named
    from opportune.components.launcher.client import Client

    port = re.search(r"at tcp/127\.0\.0\.1:(\d+)", old_up.text).group(1)  # type: ignore[union-attr]
    from opportune.schemas import topics
    from opportune.schemas.requests import Rejected, Submit
    from opportune.schemas.task import TaskRequest

    with Client("it-v020", [f"tcp/127.0.0.1:{port}"]) as client:
        request = TaskRequest(type="GoTo", owner="Bo", latest_end_s=90_000, params={"room": "Lab"})
        reply = client._ask(topics.USER_SERVICE, Submit(request=request, request_id="v3-raw"))
    assert isinstance(reply, Rejected), reply
    (error,) = reply.errors
    assert error.code == "invalid_field" and error.where == "$.request_id"
    assert "the answering peer is Opportune 0.2.0 or earlier, this peer 0.3.0" in error.detail


def test_a_0_2_0_command_line_against_this_release(old, env, tmp_path):  # noqa: F811
    deployment = up(LAYERS, "it-v030", env=env)
    try:
        deployment.wait_for(r"deployment .* up: robot it-v030 at tcp/127\.0\.0\.1:(\d+)")
        r = _old_run(old, env, "submit", *GOTO)
        assert r.returncode == 0 and re.search(r"^accepted: t1-GoTo", r.stdout, re.M), r.stdout + r.stderr
        status = _old_run(old, env, "status")
        assert status.returncode == 0 and "t1-GoTo" in status.stdout, status.stdout + status.stderr
        # a task with a request id in the pool: 0.2.0 cannot read the pool, and says which field
        assert run(env, "submit", *GOTO, "--request-id", "v3-client-2").returncode == 0
        status = _old_run(old, env, "status")
        assert status.returncode != 0 and "request_id" in status.stdout + status.stderr
    finally:
        assert deployment.stop() == 0
