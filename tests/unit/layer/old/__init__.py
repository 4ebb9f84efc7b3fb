"""Layers written against the layer API of earlier versions, kept as their authors wrote them."""
