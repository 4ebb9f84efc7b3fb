"""docs/layers.md's example layer, attached as a third party would attach it."""

from __future__ import annotations

import re
from pathlib import Path

from tests.conftest import ROOT

NAVIGATION = ROOT / "deploy" / "navigation.toml"


def third_party_layers(tmp_path: Path) -> tuple[str, dict[str, str]]:
    """docs/layers.md's example layer as a module of its own, and a file that
    attaches it next to the navigation layer: (the file, the environment)."""
    doc = (ROOT / "docs" / "layers.md").read_text()
    code = re.search(r"A whole layer, a module of your own:\n\n```python\n(.*?)```", doc, re.S).group(1)  # type: ignore[union-attr]
    (tmp_path / "my_moves.py").write_text(code)
    attach = tmp_path / "attach.toml"
    attach.write_text(
        NAVIGATION.read_text()
        + '\n[[peers]]\nname = "moves"\nkind = "layer"\nmodule = "my_moves"\n'
        + 'keys = { below_state = "data/nav/pose", up = "data/moves" }\n'
    )
    return str(attach), {"PYTHONPATH": str(tmp_path)}
