"""Scene set-up and ratio-map speed, plane detection and shadow accuracy on synthetic truth.

Recordings are rendered at 640x480 with ``lightest synth``'s default preset (at 5 frames/s)
into a temporary folder, read back through the ordinary recording and set-up path, and
every non-reference frame's ratio map, of every variant, is scored against the rendered
shadow mask: per recording for the default map, worst over each set for every variant, on
the seeds the maps were tuned on and on validation seeds never tuned on, drawn by the varied
preset (dark, saturated and photograph-like surfaces with printed pictures, two to five
occluders with thin and tall ones, one to three lights with a weak one, soft shadows,
strong exposure wander).
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple, ParamSpec, TypeVar

import numpy as np

from lightest.bench.table import BenchRow
from lightest.geometry import scene_geometry
from lightest.pipeline import prepare_scene
from lightest.ratio import DEFAULT_MAP_VARIANT, MAP_VARIANTS, ratio_maps
from lightest.recordings import open_recording
from lightest.synth import PRESETS, generate_scene, load_truth, write_synth

if TYPE_CHECKING:
    from collections.abc import Callable

    import numpy.typing as npt

    from lightest.geometry import Plane

SUITE = "ratio"

P = ParamSpec("P")
T = TypeVar("T")


class SynthCase(NamedTuple):
    """One recording of the suite: ``lightest synth --preset --seed --lights --occluders
    --exposure-jitter``, its lamps' radii drawn from 0 to ``light_radius_m`` (0: point
    lights); ``occluders`` None keeps the preset's."""

    seed: int
    lights: int
    exposure_jitter: float
    light_radius_m: float = 0.0
    preset: str = "default"
    occluders: int | None = None

    def describe(self) -> str:
        preset = "" if self.preset == "default" else f"{self.preset}, "
        plural = "s" if self.lights > 1 else ""
        occluders = "" if self.occluders is None else f", {self.occluders} occluders"
        lamps = f", lamps 0-{100 * self.light_radius_m:g} cm" if self.light_radius_m else ""
        return (
            f"seed {self.seed} ({preset}{self.lights} light{plural}{occluders}, "
            f"jitter {self.exposure_jitter:g}{lamps})"
        )


#: Scenes (seed, lights) rendered at every exposure wander: the seed fixes everything but
#: the wander's amplitude, so the jitter levels compare the variants on the same shadows.
SCENES = ((0, 1), (1, 2), (2, 3))
#: Gain within exp(+-jitter): 0.25 is the synth default, 1.0 allows a 7x swing.
JITTERS = (0.25, 0.8, 1.0)
#: The scenes the ratio maps were tuned on.
TUNED = tuple(SynthCase(seed, lights, jitter) for jitter in JITTERS for seed, lights in SCENES)
#: Seeds no option was ever tuned on, reported beside the tuned ones, scenes of the varied
#: preset: surfaces from near black to bright, saturated, photograph-like, with printed
#: pictures; two to five occluders, about four in ten boxes and cylinders thin and tall;
#: one to three lights, with two or three one of them weak (a share of 0.15-0.3 of the
#: lights' irradiance, and 0.3 of that where the dimming segment dims it, as in seeds 502
#: and 505), so shadows where it alone is blocked are faint; point lights and lamps of up to
#: 3 cm (soft shadows); exposure wander from the default to the strongest of ``JITTERS``.
VALIDATION = (
    SynthCase(501, 1, 0.5, 0.03, "varied", occluders=5),
    SynthCase(502, 2, 0.25, 0.0, "varied", occluders=4),
    SynthCase(503, 2, 1.0, 0.03, "varied", occluders=5),
    SynthCase(504, 3, 0.25, 0.03, "varied", occluders=3),
    SynthCase(505, 3, 0.8, 0.0, "varied", occluders=5),
    SynthCase(506, 3, 0.5, 0.03, "varied", occluders=2),
)
SETS = (("tuned seeds", TUNED), ("validation seeds", VALIDATION))
#: The default preset's 32 frames at 5 frames/s span the exposure wander's 2-6 s periods
#: (at 30 frames/s they see a sixth of it and the exposure barely moves).
FPS = 5.0

#: Targets of issue 23: shadow pixels right at the best single threshold, AUC of "a lower
#: ratio is shadow", plane pixels with a ratio (every frame), milliseconds a frame.
ACCURACY_TARGET, AUC_TARGET, COVERAGE_TARGET, FRAME_MS_TARGET = 95.0, 0.97, 90.0, 5.0

#: Timed calls per frame and variant; the fastest counts.
FRAME_PASSES = 3


def plane_metrics(
    found: Plane, truth_mask: npt.NDArray[np.bool_], truth_normal: npt.NDArray[np.floating]
) -> tuple[float, float]:
    """Share of the (H, W) truth plane pixels inside ``found``, and the angle (degrees)
    between its normal and ``truth_normal`` (3,), both in the color camera frame."""
    share = float((found.inliers & truth_mask).sum() / truth_mask.sum())
    unit = np.asarray(truth_normal, dtype=np.float64) / np.linalg.norm(truth_normal)
    cosine = min(1.0, abs(float(found.normal @ unit)))
    return share, math.degrees(math.acos(cosine))


def shadow_separation(
    values: npt.NDArray[np.floating], shadow: npt.NDArray[np.bool_]
) -> tuple[float, float]:
    """How well ``values < t`` tells the ``shadow`` pixels, both (n,), finite values: the
    share right at the best single threshold ``t``, and the AUC of "a lower value is shadow"
    (the chance a shadow pixel is below a lit one, ties counting half; NaN without both)."""
    # Per distinct value, in increasing order: its shadow and lit pixels.
    distinct, index = np.unique(values, return_inverse=True)
    in_shadow = np.bincount(index, weights=shadow, minlength=distinct.size)
    lit = np.bincount(index, minlength=distinct.size) - in_shadow
    shadow_below = np.concatenate([[0.0], np.cumsum(in_shadow)])
    lit_below = np.concatenate([[0.0], np.cumsum(lit)])
    # t at each distinct value, or above them all: the shadow below t, the lit above.
    right = shadow_below + (lit_below[-1] - lit_below)
    accuracy = float(right.max() / values.size) if values.size else math.nan
    pairs = shadow_below[-1] * lit_below[-1]
    below = float(lit @ (shadow_below[:-1] + in_shadow / 2))
    return accuracy, below / pairs if pairs else math.nan


def exposure_swing(exposures: npt.ArrayLike, reference: tuple[int, int]) -> float:
    """Largest factor (>= 1) between the exposure of a frame after the ``reference``
    ``[start, stop)`` frames and the reference's mean; ``exposures`` (n_frames,)."""
    exposures = np.asarray(exposures, dtype=np.float64)
    start, stop = reference
    relative = exposures[stop:] / exposures[start:stop].mean()
    return float(max(relative.max(), 1 / relative.min()))


class Scores(NamedTuple):
    """One variant's figures on one recording: per frame, milliseconds and the share of
    truth plane pixels with a ratio; over all frames, :func:`shadow_separation`."""

    frame_ms: list[float]
    covered: list[float]
    accuracy: float
    auc: float


class Measured(NamedTuple):
    """One recording's figures: seconds per set-up part and :class:`Scores` per variant."""

    geometry_s: float
    setup_s: dict[str, float]
    scores: dict[str, Scores]
    plane_share: float
    normal_deg: float
    swing: float


def _timed(work: Callable[P, T], *args: P.args, **kwargs: P.kwargs) -> tuple[T, float]:
    """``work(*args, **kwargs)`` and the seconds it took."""
    start = time.perf_counter()
    result = work(*args, **kwargs)
    return result, time.perf_counter() - start


def measure(path: Path) -> Measured:
    """Every figure of one synth recording at ``path`` (truth.json beside it)."""
    truth = load_truth(path.parent)
    setup_s, scores = {}, {}
    with open_recording(path) as recording:
        setup = prepare_scene(recording)
        stop = truth.reference_frames[1]
        colors = [frame.color for frame in recording.frames(stop)]
        intrinsics = recording.color_intrinsics
    # Timed apart from prepare_scene, whose frame reading the recordings suite measures.
    geometry, geometry_s = _timed(scene_geometry, setup.depth, intrinsics)
    plane = truth.plane_mask
    for variant in MAP_VARIANTS:
        maps, setup_s[variant] = _timed(ratio_maps, geometry, setup.reference, variant)
        maps(colors[0])  # warm caches before timing
        frame_ms, covered, values, shadow = [], [], [], []
        for index, color in enumerate(colors, start=stop):
            # Best of a few: the machine is shared, and interference only ever adds time.
            timings = [_timed(maps, color) for _ in range(FRAME_PASSES)]
            frame_ms.append(1e3 * min(seconds for _, seconds in timings))
            delta = timings[0][0].delta[plane]
            known = np.isfinite(delta)
            covered.append(float(known.mean()))
            values.append(delta[known])
            shadow.append(truth.shadow[index][plane][known])
        accuracy, auc = shadow_separation(np.concatenate(values), np.concatenate(shadow))
        scores[variant] = Scores(frame_ms, covered, accuracy, auc)
    plane_share, normal_deg = plane_metrics(geometry.plane, plane, truth.plane.normal)
    swing = exposure_swing([f.exposure for f in truth.frames], truth.reference_frames)
    return Measured(geometry_s, setup_s, scores, plane_share, normal_deg, swing)


def _record(tmp: Path, case: SynthCase) -> Measured:
    """Render ``case`` at 640x480 into ``tmp`` and measure it."""
    preset = PRESETS[case.preset]
    config = preset.replace(
        lights=case.lights,
        occluders=preset.occluders if case.occluders is None else case.occluders,
        exposure_jitter=case.exposure_jitter,
        light_radius_m=(0.0, case.light_radius_m),
        fps=FPS,
    )
    name = f"{case.preset}-seed{case.seed}-jitter{case.exposure_jitter}"
    path = write_synth(tmp / name, generate_scene(config, case.seed), fmt="folder", progress=False)
    return measure(path)


def _score_rows(label: str, scores: list[Scores]) -> list[BenchRow]:
    """The four issue-23 rows of ``label``: the worst of ``scores`` (one per recording) in
    each, milliseconds as the median frame of the slowest recording."""
    frames = sum(len(s.frame_ms) for s in scores)
    return [
        BenchRow(
            SUITE,
            f"{label}: shadow pixels right at the best threshold ({frames} frames)",
            100 * min(s.accuracy for s in scores),
            "%",
            ACCURACY_TARGET,
        ),
        BenchRow(
            SUITE,
            f"{label}: AUC of lower ratio = shadow",
            min(s.auc for s in scores),
            "",
            AUC_TARGET,
        ),
        BenchRow(
            SUITE,
            f"{label}: coverage of plane pixels, worst frame",
            100 * min(min(s.covered) for s in scores),
            "%",
            COVERAGE_TARGET,
        ),
        BenchRow(
            SUITE,
            f"{label}: ratio map 640x480, median frame",
            max(float(np.median(s.frame_ms)) for s in scores),
            "ms",
            FRAME_MS_TARGET,
            higher_is_better=False,
        ),
    ]


def run(*, sets: tuple[tuple[str, tuple[SynthCase, ...]], ...] = SETS) -> list[BenchRow]:
    """Speed, plane and shadow rows over the recordings of ``sets`` (label, cases): per
    recording for the default map, worst over each set for every variant."""
    with tempfile.TemporaryDirectory(prefix="lightest-bench-ratio-") as tmp:
        measured = [
            (label, case, _record(Path(tmp), case)) for label, cases in sets for case in cases
        ]
    n = len(measured)
    rows = []
    for variant in MAP_VARIANTS:
        setup = float(np.median([m.geometry_s + m.setup_s[variant] for _, _, m in measured]))
        rows.append(
            BenchRow(
                SUITE,
                f"{variant}: geometry + pair table, median of {n}",
                setup,
                "s",
                2.0,
                higher_is_better=False,
            )
        )
    rows.append(
        BenchRow(
            SUITE,
            f"main plane: truth plane pixels found, worst of {n}",
            100 * min(m.plane_share for _, _, m in measured),
            "%",
            98.0,
        )
    )
    rows.append(
        BenchRow(
            SUITE,
            f"main plane: normal error, worst of {n}",
            max(m.normal_deg for _, _, m in measured),
            "deg",
            1.0,
            higher_is_better=False,
        )
    )
    for label, cases in sets:
        group = [(case, m) for set_label, case, m in measured if set_label == label]
        rows.append(
            BenchRow(
                SUITE,
                f"{label}: widest exposure change from the reference",
                max(m.swing for _, m in group),
                "x",
            )
        )
        for case, m in group:
            rows += _score_rows(
                f"{DEFAULT_MAP_VARIANT}, {label}, {case.describe()}",
                [m.scores[DEFAULT_MAP_VARIANT]],
            )
        for variant in MAP_VARIANTS:
            rows += _score_rows(
                f"{variant}, {label}, worst of {len(cases)}", [m.scores[variant] for _, m in group]
            )
    return rows
