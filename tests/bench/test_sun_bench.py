"""The sun suite's rows on two short recordings (one tuned day, one validation day)."""

from __future__ import annotations

from lightest.bench.sun import run


def test_rows_of_both_sets_and_the_share_of_frames_with_a_direction() -> None:
    frames = 4
    rows = {row.case: row.value for row in run(frames=frames, seeds=(1,), validation_seeds=(11,))}
    for label in ("tuned seeds", "validation seeds"):
        share = rows[f"{label}: per-frame ransac (no priors) frames with a direction"]
        # A share of the 4 frames; a frame without a direction scores 180 degrees, and the
        # p90 of 4 errors lies 0.7 of the way from the third to the fourth.
        assert share in {0.0, 25.0, 50.0, 75.0, 100.0}
        p90 = rows[f"{label}: per-frame ransac (no priors) p90 error"]
        assert (p90 == 180.0) == (share <= 50.0)
        if share == 75.0:
            assert p90 >= 0.7 * 180.0
        for name in ("ransac median", "sun path median", "time of day median"):
            assert f"{label}: {name} error" in rows
