"""Every package folder is installed: a missing entry only shows on a non-editable install."""

from __future__ import annotations

import tomllib

from tests.conftest import ROOT


def test_every_package_folder_is_listed_in_pyproject():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(config["packages"])
    mapping = config["package-dir"]
    found = set()
    for name, folder in mapping.items():
        if (ROOT / folder / "__main__.py").is_file() and not (ROOT / folder / "__init__.py").exists():
            found.add(name)  # `opportune` itself: only __main__.py (python -m opportune)
        for init in (ROOT / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / folder)
            found.add(".".join([name, *rel.parts]))
    # the data folders of deploy/ and schemas/ (no __init__.py) are listed too, so they ship as data,
    # and so is the dashboard's page (setuptools warns of a folder it could import but is not told of)
    data = {
        f"opportune.{top}.{d.name}"
        for top in ("deploy", "schemas")
        for d in (ROOT / top).iterdir()
        if d.is_dir() and not (d / "__init__.py").exists() and d.name != "__pycache__" and any(d.iterdir())
        and d.name != "credentials"  # made by opportune certs, never shipped
    } | {"opportune.components.dashboard.static"}
    assert (ROOT / "components" / "dashboard" / "static" / "index.html").is_file()
    assert found | data == listed
