"""The sun suite's rows on short recordings (tuned days of both kinds, one validation day)."""

from __future__ import annotations

import math

from lightest.bench.sun import run


def test_rows_of_both_sets_and_the_share_of_frames_with_a_direction() -> None:
    frames = 4
    rows = {
        row.case: row.value
        for row in run(frames=frames, seeds=(1,), tuned_varied=(28,), validation_seeds=(11,))
    }
    # The tuned set pools the default day and the varied one.
    assert "seed 1: ransac median error" in rows and "seed 28: ransac median error" in rows
    for label, count in (("tuned seeds", 2 * frames), ("validation seeds", frames)):
        share = rows[f"{label}: per-frame ransac (no priors) frames with a direction"]
        # A share of the set's frames; a frame without a direction scores 180 degrees, and
        # the p90 of n errors lies 0.9 (n - 1) into them: at 180 with two misses, and with
        # one, that far past the next error towards 180.
        missing = round(count * (1.0 - share / 100.0))
        assert math.isclose(share, 100.0 * (count - missing) / count)
        p90 = rows[f"{label}: per-frame ransac (no priors) p90 error"]
        assert (p90 == 180.0) == (missing >= 2)
        if missing == 1:
            assert p90 >= (0.9 * (count - 1) % 1.0) * 180.0
        for name in ("ransac median", "sun path median", "time of day median"):
            assert f"{label}: {name} error" in rows
