"""lightest: real-time estimation of point lights and ambient from cast shadows in RGB-D."""

from __future__ import annotations

import os

# The per-frame path is many small matrix products on a few cores that also run the frame
# decoding threads and the llvmpipe rasterizer; OpenBLAS's own worker threads only contend
# with those (they spin between calls). Measured on the 2-core reference machine, lights
# suite: per-frame median 37 -> 34 ms, p99 2.3 -> 1.9 s. A value already set, or numpy
# imported before lightest, is left alone.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

__version__ = "0.1.0"
