"""components/errors.py: every error Opportune raises past a module derives from OpportuneError.

Read from the source, so no module needs importing (the ROS 2 bridge's needs
its extra): each public class of components/ and schemas/ that is an
exception, through its bases' names, has OpportuneError among its ancestors,
and the tree the module's docstring draws names each of them."""

from __future__ import annotations

import ast
import builtins

from opportune.components import errors
from tests.conftest import ROOT

BUILTIN = {name for name, value in vars(builtins).items() if isinstance(value, type) and issubclass(value, BaseException)}


def classes() -> dict[str, tuple[list[str], str]]:
    """Every class of the product: its bases' names and where it is."""
    found: dict[str, tuple[list[str], str]] = {}
    for folder in ("components", "schemas"):
        for path in (ROOT / folder).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, ast.ClassDef):
                    bases = [b.id if isinstance(b, ast.Name) else b.attr if isinstance(b, ast.Attribute) else ""
                             for b in node.bases]  # fmt: skip
                    found.setdefault(node.name, (bases, f"{path.relative_to(ROOT)}:{node.lineno}"))
    return found


def ancestors(name: str, known: dict[str, tuple[list[str], str]]) -> set[str]:
    seen: set[str] = set()
    todo = [name]
    while todo:
        for base in known.get(todo.pop(), ([], ""))[0]:
            if base not in seen:
                seen.add(base)
                todo.append(base)
    return seen


def test_every_public_error_of_the_product_derives_from_opportune_error():
    known = classes()
    exceptions = {name: where for name, (_, where) in known.items()
                  if not name.startswith("_") and ancestors(name, known) & BUILTIN}  # fmt: skip
    assert {"InputError", "DecodeError", "TimeError", "JournalError", "LaunchError"} <= set(exceptions)
    astray = {f"{name} ({where})" for name, where in exceptions.items()
              if name != "OpportuneError" and "OpportuneError" not in ancestors(name, known)}  # fmt: skip
    assert not astray, f"not an OpportuneError: {sorted(astray)}"
    undrawn = {name for name in exceptions if name not in (errors.__doc__ or "")}
    assert not undrawn, f"components/errors.py's tree does not name {sorted(undrawn)}"
