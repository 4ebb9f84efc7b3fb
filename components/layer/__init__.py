"""The layer API: write a layer of the hierarchy as a peer (docs/layers.md)."""

from .api import Layer, LayerConfig, Link, Upward, build_layer, run_layer
from .keys import layer_keys, resolve

__all__ = ["Layer", "LayerConfig", "Link", "Upward", "build_layer", "layer_keys", "resolve", "run_layer"]
