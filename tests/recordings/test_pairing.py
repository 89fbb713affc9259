"""Nearest-timestamp pairing of depth to color."""

from __future__ import annotations

import numpy as np

from lightest.recordings import StampedImage
from lightest.recordings.recording import _Nearest


def _stream(stamps: list[float]) -> list[StampedImage]:
    return [StampedImage(t, np.full((1, 1), i)) for i, t in enumerate(stamps)]


def test_nearest_within_half_period() -> None:
    depth = _Nearest(iter(_stream([0.004, 0.037, 0.071, 0.2])), tolerance=0.5 / 30)
    picks = [depth.nearest(t) for t in (0.0, 0.0333, 0.0667, 0.1, 0.1333, 0.2)]
    ids = [None if p is None else int(p.image[0, 0]) for p in picks]
    # 0.1 and 0.1333 have no depth within 16.7 ms; 0.2 matches exactly.
    assert ids == [0, 1, 2, None, None, 3]


def test_stream_is_consumed_lazily() -> None:
    consumed: list[float] = []

    def stream():
        for item in _stream([0.0, 0.033, 0.066, 0.1, 0.133]):
            consumed.append(item.timestamp)
            yield item

    depth = _Nearest(stream(), tolerance=0.016)
    depth.nearest(0.034)
    # Only what is needed to bracket the query has been read.
    assert consumed == [0.0, 0.033, 0.066]
