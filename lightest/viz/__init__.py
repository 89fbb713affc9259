"""Pictures of estimates: shadow-map contours over frames (Jiddi et al. Fig. 2, column 1) and
intensities over time (Fig. 4). Drawn with OpenCV, so no plotting library is needed; a whole
run in the rerun viewer with :mod:`lightest.viz.rerun` (the optional extra ``rerun``)."""

from __future__ import annotations

from lightest.viz.contours import draw_shadow_contours, light_color, shadow_outlines
from lightest.viz.plot import plot_series

__all__ = ["draw_shadow_contours", "light_color", "plot_series", "shadow_outlines"]
