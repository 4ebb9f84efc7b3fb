"""The layer API's implementation (docs/layers.md); a layer imports it from :mod:`opportune.layer`.

Version 0.2 documented ``from opportune.components.layer import Layer, ...``: those
names still resolve until 0.4.0, each with a DeprecationWarning naming
``opportune.layer``, the one module whose ``__all__`` is the supported surface.
"""

from __future__ import annotations

import warnings
from typing import Any

from . import api, roles

OLD: dict[str, Any] = {
    name: getattr(api, name) for name in ("Layer", "LayerConfig", "Link", "Upward", "build_layer", "run_layer")
} | {name: getattr(roles, name) for name in ("layer_keys", "resolve")}


def __getattr__(name: str) -> Any:
    if name not in OLD:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    warnings.warn(
        f"opportune.components.layer.{name} is deprecated since 0.3.0 and goes in 0.4.0: "
        f"import {name} from opportune.layer",
        DeprecationWarning,
        stacklevel=2,
    )
    return OLD[name]
