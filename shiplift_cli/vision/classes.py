"""The detector's classes, which are the load's colours: the one place their names, their order
(class ids 0, 1, 2 of every dataset, label file and model) and the renderer's sRGB albedo of
each are written."""

from __future__ import annotations

__all__ = ["BRICK_COLORS", "COLOURS"]

BRICK_COLORS = {"red": (201, 26, 9), "green": (0, 146, 71), "blue": (0, 87, 168)}
COLOURS = tuple(BRICK_COLORS)
