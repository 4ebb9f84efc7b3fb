"""The data folder (components/runtime/datadir.py): the checkout inside one, per user outside; old journals kept
to a bounded number."""

from __future__ import annotations

from opportune.components.runtime.datadir import checkout_root, data_dir, prune_old_journals
from tests.conftest import ROOT


def test_the_data_folder_is_the_checkout_inside_one_and_per_user_outside(tmp_path, monkeypatch):
    monkeypatch.delenv("OPPORTUNE_DATA_DIR", raising=False)
    monkeypatch.chdir(ROOT / "docs")
    assert checkout_root() == ROOT and data_dir() == ROOT
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "share"))
    assert data_dir() == tmp_path / "share" / "opportune"
    monkeypatch.setenv("OPPORTUNE_DATA_DIR", str(tmp_path / "mine"))
    assert data_dir() == tmp_path / "mine"


def test_old_journals_are_kept_to_a_bounded_number(tmp_path):
    for k in range(8):
        for suffix in ("", "-wal"):
            (tmp_path / f"office-r1-task.sqlite.{1000 + k}.5.old{suffix}").write_text("x")
    (tmp_path / "demo-r1-task.sqlite.7.0.old").write_text("x")
    (tmp_path / "office-r1-task.sqlite").write_text("the live one")
    removed = prune_old_journals(tmp_path, keep=5)
    assert len(removed) == 6  # the three oldest, each with its -wal
    left = sorted(p.name for p in tmp_path.iterdir())
    assert "office-r1-task.sqlite" in left and "demo-r1-task.sqlite.7.0.old" in left
    assert [n for n in left if n.startswith("office") and n.endswith(".old")] == [
        f"office-r1-task.sqlite.{1000 + k}.5.old" for k in range(3, 8)
    ]
