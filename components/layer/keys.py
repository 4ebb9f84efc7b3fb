"""Deprecated since 0.3.0, gone in 0.4.0: the roles a layer serves are in :mod:`.roles`,
and a layer imports them from :mod:`opportune.layer` (the supported surface).

Version 0.2's docs imported ``publishes``, ``subscribes`` and the rest from here;
each name still resolves, with a DeprecationWarning saying where it lives now.
"""

from __future__ import annotations

import warnings
from typing import Any

from . import roles

PUBLIC = frozenset({"publishes", "subscribes", "answers", "asks", "watches", "Use", "resolve", "layer_keys"})


def __getattr__(name: str) -> Any:
    if not hasattr(roles, name):
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    where = "opportune.layer" if name in PUBLIC else "opportune.components.layer.roles"
    warnings.warn(
        f"opportune.components.layer.keys.{name} is deprecated since 0.3.0 and goes in 0.4.0: "
        f"import {name} from {where}",
        DeprecationWarning,
        stacklevel=2,
    )
    return getattr(roles, name)
