"""lightest: real-time estimation of point lights and ambient from cast shadows in RGB-D."""

from __future__ import annotations

import os

# The per-frame path is many small matrix products and image resizes on a few cores that
# also run the frame decoding threads and the llvmpipe rasterizer; OpenBLAS's and OpenCV's
# own worker threads only contend with those (OpenBLAS's spin between calls). Measured on
# the 2-core reference machine, lights suite: OpenBLAS, per-frame median 37 -> 34 ms, p99
# 2.3 -> 1.9 s; OpenCV (two of the recordings), ratio stage median 18 -> 16.5 ms, per-frame
# 42.5 -> 40.5 ms. A value already set, or numpy or cv2 imported before lightest, is left
# alone.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OPENCV_FOR_THREADS_NUM", "1")

__version__ = "0.1.0"
