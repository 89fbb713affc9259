"""Metrics of light estimates against the committed recording's truth (recordings/default)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from lightest.evaluate import (
    evaluate,
    frame_estimate,
    match_frame,
    merge,
    true_shares,
    turn_deg,
)
from lightest.interfaces import Light, LightEstimate
from lightest.synth import Segment, load_truth

DEFAULT = Path(__file__).resolve().parents[1] / "recordings" / "default"


@pytest.fixture(scope="module")
def truth():
    return load_truth(DEFAULT)


def perfect_lines(truth, *, shift=(0.0, 0.0, 0.0), cct=True):
    """JSON-line dicts of the exact truth (every frame, reference frames included)."""
    lines = []
    for state in truth.frames:
        ambient, shares = true_shares(state)
        lights = [
            {
                "id": i,
                "position": list(np.add(light.position, shift)),
                "intensity": float(shares[i]),
                "color": [1.0, 1.0, 1.0],
                "cct_k": light.cct_k if cct else None,
                "correlation": 0.9,
            }
            for i, light in enumerate(state.lights)
            if light.on
        ]
        lines.append(
            {
                "frame": state.index,
                "timestamp": state.timestamp,
                "lights": lights,
                "ambient": ambient,
                "timing_ms": {"total": 10.0 + state.index},
            }
        )
    return lines


def test_exact_estimates_score_perfectly(truth) -> None:
    result = evaluate(perfect_lines(truth), truth)
    start, stop = truth.reference_frames
    assert result.frames == len(truth.frames) - (stop - start)
    assert result.precision == result.recall == 1.0
    assert result.median_position_error_m == 0.0
    assert result.median_distance_error_m == result.median_direction_error_deg == 0.0
    assert result.intensity_mae == pytest.approx(0.0, abs=1e-12)
    assert result.ambient_mae == pytest.approx(0.0, abs=1e-12)
    assert result.max_jitter_m == pytest.approx(0.0, abs=1e-12)
    assert result.response_frames and max(result.response_frames) == 0
    assert result.median_cct_error_k == 0.0
    assert sorted(result.total_ms) == [10.0 + i for i in range(stop, len(truth.frames))]


def test_a_segment_left_out_scores_as_before(truth) -> None:
    # A recording generated without, say, its move has that segment empty.
    cut = truth.segments[-1].stop
    empty = Segment("move", cut, cut, light=0)
    shortened = dataclasses.replace(truth, segments=(*truth.segments, empty))
    result = evaluate(perfect_lines(truth), shortened)
    assert result.precision == result.recall == 1.0
    assert result.max_jitter_m == pytest.approx(0.0, abs=1e-12)


def test_truth_shares_sum_to_one(truth) -> None:
    for state in truth.frames:
        ambient, shares = true_shares(state)
        assert ambient + shares.sum() == pytest.approx(1.0)
    # In the dim segment the dimmed light's share falls below its static share.
    static = true_shares(truth.frames[truth.segments[1].start])[1]
    dim = next(s for s in truth.segments if s.name == "dim")
    middle = true_shares(truth.frames[(dim.start + dim.stop) // 2])[1]
    assert middle[dim.light] < static[dim.light] - 0.05


def test_position_offset_is_measured(truth) -> None:
    result = evaluate(perfect_lines(truth, shift=(0.03, 0.0, 0.04)), truth)
    assert result.median_position_error_m == pytest.approx(0.05)
    assert result.recall == 1.0
    assert max(result.response_frames) == 0
    far = evaluate(perfect_lines(truth, shift=(0.0, 0.3, 0.0)), truth)
    assert far.recall == 1.0  # inside the 0.5 m gate
    assert max(far.response_frames) > 3  # but never within 0.1 m of a changed light
    outside = evaluate(perfect_lines(truth, shift=(0.0, 0.6, 0.0)), truth)
    assert outside.recall == outside.precision == 0.0
    assert math.isnan(outside.median_position_error_m)


def test_distance_and_direction_errors_split_the_position_error(truth) -> None:
    centre = truth.plane.centre
    # Every light 10 % farther along its own direction from the plane centre: a pure
    # distance error, which the direction error does not see.
    lines = perfect_lines(truth)
    for line in lines:
        for light in line["lights"]:
            light["position"] = list(centre + 1.1 * (np.asarray(light["position"]) - centre))
    farther = evaluate(lines, truth)
    assert farther.distance_bias_m > 0.1
    assert farther.median_distance_error_m == pytest.approx(farther.median_position_error_m)
    assert farther.median_direction_error_deg == pytest.approx(0.0, abs=1e-5)
    # A shift across the direction: mostly a direction error, of about shift / distance.
    lines = perfect_lines(truth)
    for line in lines:
        for light in line["lights"]:
            away = np.asarray(light["position"]) - centre
            across = np.cross(away, truth.plane.normal)
            light["position"] = list(centre + away + 0.05 * across / np.linalg.norm(across))
    across = evaluate(lines, truth)
    distance = np.median(
        [np.linalg.norm(np.asarray(light.position) - centre) for light in truth.lights]
    )
    assert across.median_direction_error_deg == pytest.approx(np.degrees(0.05 / distance), rel=0.2)
    assert across.median_distance_error_m < 0.002


def test_missing_and_spurious_lights_count(truth) -> None:
    lines = perfect_lines(truth)
    weak = 1
    spurious = {**lines[-1]["lights"][0], "id": 9, "position": [5.0, 5.0, 5.0]}
    for line in lines:
        line["lights"] = [light for light in line["lights"] if light["id"] != weak]
        line["lights"].append(spurious)
    result = evaluate(lines, truth)
    on_weak = sum(truth.frames[i].lights[weak].on for i in range(*_estimated(truth)))
    on_all = sum(light.on for i in range(*_estimated(truth)) for light in truth.frames[i].lights)
    frames = result.frames
    assert result.true_lights == on_all
    assert result.matched_lights == on_all - on_weak
    assert result.estimated_lights == result.matched_lights + frames
    assert result.recall == pytest.approx((on_all - on_weak) / on_all)
    assert result.precision == pytest.approx(
        result.matched_lights / (result.matched_lights + frames)
    )


def test_ambient_and_intensity_errors(truth) -> None:
    lines = perfect_lines(truth)
    for line in lines:
        line["ambient"] += 0.1
        for light in line["lights"]:
            light["intensity"] -= 0.02
    result = evaluate(lines, truth)
    assert result.ambient_mae == pytest.approx(0.1)
    assert result.intensity_mae == pytest.approx(0.02)


def test_switched_light_left_on_lags_until_back_on(truth) -> None:
    switch = next(s for s in truth.segments if s.name == "switch")
    light = truth.lights[switch.light]
    lines = perfect_lines(truth)
    for line in lines[switch.start : switch.stop]:
        if all(entry["id"] != switch.light for entry in line["lights"]):
            line["lights"].append({**line["lights"][0], "position": list(light.position)})
    off = sum(not truth.frames[i].lights[switch.light].on for i in range(switch.start, switch.stop))
    result = evaluate(lines, truth)
    assert result.precision == pytest.approx(1 - off / result.estimated_lights)
    # Wrong while off; right again once the light comes back on.
    assert off >= 1
    assert max(result.response_frames) == off


def test_jitter_of_a_static_light(truth) -> None:
    static = next(s for s in truth.segments if s.name == "static")
    lines = perfect_lines(truth)
    for k, line in enumerate(lines[static.start : static.stop]):
        line["lights"][0]["position"][0] += 0.02 * (-1) ** k
    result = evaluate(lines, truth)
    assert result.max_jitter_m == pytest.approx(0.02)
    assert min(result.jitter_m) == pytest.approx(0.0, abs=1e-12)


def test_spread_of_a_still_light_while_another_moves(truth) -> None:
    move = next(s for s in truth.segments if s.name == "move")
    lines = perfect_lines(truth)
    for k, line in enumerate(lines[move.start : move.stop]):
        line["lights"][1]["position"][0] += 0.03 * (-1) ** k  # light 1 holds still there
    result = evaluate(lines, truth)
    assert result.max_still_spread_m == pytest.approx(0.03)
    # Light 0 moves, so it is not counted there; the switch segment counts the light that
    # stays on, the dim segment both.
    assert len(result.still_spread_m) == 4
    assert result.median_still_spread_m == pytest.approx(0.0, abs=1e-12)
    assert result.max_jitter_m == pytest.approx(0.0, abs=1e-12)


def test_light_estimates_and_lines_agree(truth) -> None:
    lines = perfect_lines(truth, cct=False)
    estimates = [
        LightEstimate(
            line["frame"],
            line["timestamp"],
            tuple(
                Light(e["id"], e["position"], e["intensity"], e["color"], math.nan, 0.9)
                for e in line["lights"]
            ),
            line["ambient"],
            np.ones(3),
            line["timing_ms"],
        )
        for line in lines
    ]
    assert (
        frame_estimate(estimates[7]).lights[0].position.tolist()
        == lines[7]["lights"][0]["position"]
    )
    a, b = evaluate(estimates, truth), evaluate(lines, truth)
    assert a == b
    assert a.cct_errors_k == ()


def test_matching_is_one_to_one(truth) -> None:
    state = truth.frames[truth.reference_frames[1]]
    line = perfect_lines(truth)[state.index]
    line["lights"].append(dict(line["lights"][0]))  # a duplicate of light 0
    match = match_frame(state, frame_estimate(line))
    assert sorted(t for t, _ in match.pairs) == [0, 1]
    assert match.n_estimated == 3


def test_merge_pools_counts_and_samples(truth) -> None:
    one = evaluate(perfect_lines(truth), truth)
    two = evaluate(perfect_lines(truth, shift=(0.0, 0.0, 0.1)), truth)
    both = merge([one, two])
    assert both.frames == 2 * one.frames
    assert both.matched_lights == one.matched_lights + two.matched_lights
    assert both.median_position_error_m == pytest.approx(0.05)


def _estimated(truth) -> tuple[int, int]:
    return truth.reference_frames[1], len(truth.frames)


def test_turn_is_the_angle_seen_from_the_centre() -> None:
    centre = np.array([1.0, 2.0, 0.0])
    x, y, diagonal = np.array([2.0, 0.0, 0.0]), np.array([0.0, 3.0, 0.0]), np.ones(3)
    assert turn_deg(centre + x, centre + y, centre) == pytest.approx(90)
    assert turn_deg(centre + diagonal, centre + 2 * diagonal, centre) == pytest.approx(0, abs=1e-6)
