"""The navigation layer, under the subtask layer: moves along the map's edges, publishes poses."""
