"""The wire helpers (components/runtime/wire.py): a key's stars filled with chunks."""

from __future__ import annotations

import pytest

from opportune.components.runtime.wire import fill


def test_stars_are_filled_with_chunks():
    assert fill("opportune/r/data/status/*", ("t1-GoTo",)) == "opportune/r/data/status/t1-GoTo"
    with pytest.raises(ValueError, match="1 '\\*' to fill"):
        fill("opportune/r/data/status/*", ())
    with pytest.raises(ValueError, match="not a valid key chunk"):
        fill("opportune/r/data/status/*", ("a/b",))
