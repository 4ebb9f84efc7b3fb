"""The memory-tracing debug hook (components/runtime/memory.py): off unless asked, its variable read strictly."""

from __future__ import annotations

from pathlib import Path

import pytest

from opportune.components.runtime import memory


def test_the_variable_names_a_folder_and_a_period() -> None:
    assert memory.parse("/tmp/traces") == (Path("/tmp/traces"), 60.0)
    assert memory.parse("/tmp/traces,15") == (Path("/tmp/traces"), 15.0)
    for bad in ("", ",15", "/tmp/t,soon", "/tmp/t,0", "/tmp/t,-3"):
        with pytest.raises(ValueError, match=memory.VARIABLE):
            memory.parse(bad)


def test_nothing_is_traced_unless_asked(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(memory.VARIABLE, raising=False)
    assert memory.start_if_asked("task") is None
    monkeypatch.setenv(memory.VARIABLE, "/tmp/t,never")
    with pytest.raises(ValueError, match="not a number"):
        memory.start_if_asked("task")
