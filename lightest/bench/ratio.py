"""Scene set-up and ratio-map speed, plane detection and shadow accuracy on synthetic truth.

Recordings are rendered at 640x480 with ``lightest synth``'s default preset (at 5 frames/s)
into a temporary folder, read back through the ordinary recording and set-up path, and
every non-reference frame's ratio map is scored against the rendered shadow mask, per
variant and per strength of the auto-exposure wander (the exposure robustness is what the
variants differ in).
"""

from __future__ import annotations

import math
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple, ParamSpec, TypeVar

import numpy as np

from lightest.bench.table import BenchRow
from lightest.geometry import scene_geometry
from lightest.pipeline import prepare_scene
from lightest.ratio import VARIANTS, RatioConfig, RatioEstimator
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
    """One recording of the suite: ``lightest synth --seed --lights --exposure-jitter``."""

    seed: int
    lights: int
    exposure_jitter: float


#: Scenes (seed, lights) rendered at every exposure wander: the seed fixes everything but
#: the wander's amplitude, so the jitter levels compare the variants on the same shadows.
SCENES = ((0, 1), (1, 2), (2, 3))
#: Gain within exp(+-jitter): 0.25 is the synth default, 1.0 allows a 7x swing.
JITTERS = (0.25, 0.8, 1.0)
CASES = tuple(SynthCase(seed, lights, jitter) for jitter in JITTERS for seed, lights in SCENES)
#: The default preset's 32 frames at 5 frames/s span the exposure wander's 2-6 s periods
#: (at 30 frames/s they see a sixth of it and the exposure barely moves).
FPS = 5.0

#: A plane pixel counts as shadowed below this ratio: 0.7 in linear light as tests/ratio
#: use; the ``paper`` ratio is one of CIE L*, where linear 0.7 is about 0.85 at the plane's
#: levels (L* 30-50).
SHADOW_BELOW = {"paper": 0.85, "gain": 0.7, "ratio": 0.7}
RATIO_SCALE = {"paper": "L*", "gain": "linear", "ratio": "linear"}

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


def shadow_scores(
    delta: npt.NDArray[np.floating],
    shadow: npt.NDArray[np.bool_],
    truth_plane: npt.NDArray[np.bool_],
    *,
    below: float,
) -> tuple[float, float]:
    """Share of classified truth plane pixels whose ``delta < below`` agrees with the truth
    ``shadow``, and the share of truth plane pixels classified (finite ``delta``); all
    (H, W). Correctness is NaN when nothing is classified."""
    known = truth_plane & np.isfinite(delta)
    count = int(known.sum())
    correct = float(((delta < below) == shadow)[known].mean()) if count else math.nan
    return correct, count / int(truth_plane.sum())


def exposure_swing(exposures: npt.ArrayLike, reference: tuple[int, int]) -> float:
    """Largest factor (>= 1) between the exposure of a frame after the ``reference``
    ``[start, stop)`` frames and the reference's mean; ``exposures`` (n_frames,)."""
    exposures = np.asarray(exposures, dtype=np.float64)
    start, stop = reference
    relative = exposures[stop:] / exposures[start:stop].mean()
    return float(max(relative.max(), 1 / relative.min()))


class Measured(NamedTuple):
    """One recording's figures: seconds per set-up part, per-frame lists per variant."""

    geometry_s: float
    setup_s: dict[str, float]
    frame_ms: dict[str, list[float]]
    correct: dict[str, list[float]]
    covered: dict[str, list[float]]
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
    setup_s, frame_ms = {}, defaultdict(list)
    correct, covered = defaultdict(list), defaultdict(list)
    with open_recording(path) as recording:
        setup = prepare_scene(recording)
        stop = truth.reference_frames[1]
        colors = [frame.color for frame in recording.frames(stop)]
        intrinsics = recording.color_intrinsics
    # Timed apart from prepare_scene, whose frame reading the recordings suite measures.
    geometry, geometry_s = _timed(scene_geometry, setup.depth, intrinsics)
    for variant in VARIANTS:
        estimator, setup_s[variant] = _timed(
            RatioEstimator, geometry, setup.reference, config=RatioConfig(variant=variant)
        )
        estimator(colors[0])  # warm caches before timing
        for index, color in enumerate(colors, start=stop):
            # Best of a few: the machine is shared, and interference only ever adds time.
            timings = [_timed(estimator, color) for _ in range(FRAME_PASSES)]
            ratio_map = timings[0][0]
            frame_ms[variant].append(1e3 * min(seconds for _, seconds in timings))
            right, share = shadow_scores(
                ratio_map.delta,
                truth.shadow[index],
                truth.plane_mask,
                below=SHADOW_BELOW[variant],
            )
            correct[variant].append(right)
            covered[variant].append(share)
    plane_share, normal_deg = plane_metrics(geometry.plane, truth.plane_mask, truth.plane.normal)
    swing = exposure_swing([f.exposure for f in truth.frames], truth.reference_frames)
    return Measured(geometry_s, setup_s, frame_ms, correct, covered, plane_share, normal_deg, swing)


def run(*, cases: tuple[SynthCase, ...] = CASES) -> list[BenchRow]:
    """Speed, plane and shadow-classification rows over ``cases`` (640x480 recordings)."""
    measured: list[tuple[SynthCase, Measured]] = []
    with tempfile.TemporaryDirectory(prefix="lightest-bench-ratio-") as tmp:
        for case in cases:
            config = PRESETS["default"].replace(
                lights=case.lights, exposure_jitter=case.exposure_jitter, fps=FPS
            )
            scene = generate_scene(config, case.seed)
            path = write_synth(
                Path(tmp) / f"seed{case.seed}-jitter{case.exposure_jitter}",
                scene,
                fmt="folder",
                progress=False,
            )
            measured.append((case, measure(path)))
    n = len(measured)
    rows = []
    for variant in VARIANTS:
        setup = float(np.median([m.geometry_s + m.setup_s[variant] for _, m in measured]))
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
        frames = np.concatenate([m.frame_ms[variant] for _, m in measured])
        rows.append(
            BenchRow(
                SUITE,
                f"{variant}: ratio map 640x480, median of {frames.size} frames",
                float(np.median(frames)),
                "ms",
                5.0,
                higher_is_better=False,
            )
        )
    rows.append(
        BenchRow(
            SUITE,
            f"main plane: truth plane pixels found, worst of {n}",
            100 * min(m.plane_share for _, m in measured),
            "%",
            98.0,
        )
    )
    rows.append(
        BenchRow(
            SUITE,
            f"main plane: normal error, worst of {n}",
            max(m.normal_deg for _, m in measured),
            "deg",
            1.0,
            higher_is_better=False,
        )
    )
    for jitter in sorted({case.exposure_jitter for case in cases}):
        group = [m for case, m in measured if case.exposure_jitter == jitter]
        rows.append(
            BenchRow(
                SUITE,
                f"jitter {jitter:.2f}: widest exposure change from the reference",
                max(m.swing for m in group),
                "x",
            )
        )
        for variant in VARIANTS:
            correct = np.concatenate([m.correct[variant] for m in group])
            covered = np.concatenate([m.covered[variant] for m in group])
            below = f"<{SHADOW_BELOW[variant]:g} {RATIO_SCALE[variant]}"
            label = f"{variant} ({below}), jitter {jitter:.2f}"
            rows.append(
                BenchRow(
                    SUITE,
                    f"{label}: shadow correct, mean of {correct.size} frames",
                    100 * float(np.nanmean(correct)),
                    "%",
                    95.0,
                )
            )
            rows.append(
                BenchRow(
                    SUITE, f"{label}: coverage, worst frame", 100 * float(covered.min()), "%", 90.0
                )
            )
    return rows
