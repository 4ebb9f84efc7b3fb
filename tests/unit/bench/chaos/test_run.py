"""The chaos bench's deployment (components/bench/chaos/run.py): every kind restarted on failure, its files where told."""

from __future__ import annotations

from opportune.components.bench.chaos.plan import KINDS
from opportune.components.bench.chaos.run import chaos_deployment
from opportune.components.launcher.deployment import find_deployment


def test_the_chaos_deployment_restarts_every_kind_and_keeps_its_files_where_told(tmp_path):
    d = chaos_deployment(find_deployment("chaos"), tmp_path)
    assert sorted(p.kind for p in d.file.peers) == sorted(KINDS)
    assert all(d.restart_policy(p) == "on-failure" for p in d.file.peers) and d.file.port == 0
    by_kind = {p.kind: p for p in d.file.peers}
    assert by_kind["recorder"].config["folder"] == str(tmp_path)
    assert by_kind["task"].config["journal_folder"] == str(tmp_path)
    world = by_kind["world"].config["scenario"]
    assert world == "chaos"  # deploy/scenarios/chaos.toml: every window ends before the mission does
