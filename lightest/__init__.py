"""lightest: real-time estimation of point lights and ambient from cast shadows in RGB-D."""

from __future__ import annotations

__version__ = "0.1.0"
