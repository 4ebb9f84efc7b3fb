"""The wire's base (schemas/common.py): every wire type strict, nested ones too; one closed set of error codes,
each documented."""

from __future__ import annotations

import re

import msgspec.inspect as mi

from opportune.schemas.common import ERROR_CODES
from opportune.schemas.registry import TYPES
from tests.conftest import ROOT, structs_in


def test_every_wire_type_is_strict_nested_ones_too():
    for name, kind in TYPES.items():
        for struct in structs_in(mi.type_info(kind)):
            assert struct.forbid_unknown_fields, f"{name}: {struct.cls.__name__}"


def test_every_error_code_is_documented_and_every_documented_code_exists():
    text = (ROOT / "docs" / "errors.md").read_text()
    first_cells = re.findall(r"^\| ([^|]+) \|", text, re.M)  # the code column of every table row
    documented = {code for cell in first_cells for code in re.findall(r"`([a-z_]+)`", cell)}
    assert ERROR_CODES - documented == set(), "codes missing from docs/errors.md"
    assert documented - ERROR_CODES == set(), "docs/errors.md lists codes the code does not have"


def test_every_code_in_the_code_is_one_of_the_closed_set():
    used: set[str] = set()
    for path in [*(ROOT / "components").rglob("*.py"), *(ROOT / "schemas").rglob("*.py")]:
        used |= set(re.findall(r"\bcode=\"([a-z_]+)\"", path.read_text()))
    assert used - ERROR_CODES == set()
