"""The one exception of the geometry package."""

from __future__ import annotations


class GeometryError(ValueError):
    """The scene geometry cannot be recovered (no valid depth, no main plane); one line."""
