"""One-time scene set-up shared by every command: reference image and main-plane geometry,
and the frames to estimate after it (:func:`open_replay`)."""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from lightest.geometry import GEOMETRY_FRAMES, GeometryError, average_depth, scene_geometry
from lightest.ratio import IMAGE_SUFFIXES, find_reference_frames, load_reference_image, mean_color
from lightest.recordings import open_recording

if TYPE_CHECKING:
    from collections.abc import Iterator

    import numpy as np
    import numpy.typing as npt

    from lightest.geometry import SceneGeometry
    from lightest.interfaces import RGBDFrame
    from lightest.recordings import Recording

Span = tuple[int, int | None]


class SetupError(ValueError):
    """A scene that cannot be set up (no reference, no plane, sizes that disagree)."""


@dataclass(frozen=True)
class SceneSetup:
    """What the per-frame work needs, computed once.

    ``reference``: (H, W, 3) float32 sRGB in [0, 255], the near-ambient image.
    ``reference_frames``: the recording's frames it averages, or None for an external one.
    ``depth``: (H, W) float32 metres, median of the geometry frames (NaN invalid).
    """

    reference: npt.NDArray[np.float32]
    reference_frames: tuple[int, int] | None
    depth: npt.NDArray[np.float32]
    geometry: SceneGeometry

    @property
    def skipped(self) -> range:
        """Indices of the reference frames, which get no estimate (empty for an external
        reference)."""
        return range(*self.reference_frames) if self.reference_frames else range(0)


def clamp_span(span: Span, total: int, what: str) -> tuple[int, int]:
    """``span`` cut to the recording's ``total`` frames; selecting nothing is an error."""
    start, stop = span[0], total if span[1] is None else min(span[1], total)
    if start >= stop:
        shown = f"{span[0]}:{'' if span[1] is None else span[1]}"
        msg = f"{what} {shown} select no frame (the recording has {total})"
        raise SetupError(msg)
    return start, stop


def prepare_scene(
    recording: Recording,
    *,
    reference_frames: Span | None = None,
    reference: str | Path | None = None,
    geometry_frames: Span | None = None,
) -> SceneSetup:
    """Reference image and geometry of ``recording``.

    The reference is ``reference_frames`` averaged, or the image file / recording at
    ``reference``, or the reference segment a ``truth.json`` beside the recording names.
    The geometry is the median depth of ``geometry_frames`` (default: the reference frames,
    else the first frames). Raises :class:`SetupError`.
    """
    total = len(recording)
    span = reference_frames
    if reference is None and span is None:
        span = find_reference_frames(recording.path)
        if span is None:
            msg = (
                f"{recording.path}: no reference image: give --reference-frames A:B or "
                "--reference PATH (no truth.json with reference_frames next to it)"
            )
            raise SetupError(msg)
    used = None if span is None else clamp_span(span, total, "reference frames")
    g_start, g_stop = clamp_span(
        geometry_frames or used or (0, GEOMETRY_FRAMES), total, "geometry frames"
    )
    g_stop = min(g_stop, g_start + GEOMETRY_FRAMES)
    # The geometry frames are usually the reference frames: one pass decodes them for both.
    depths: list[npt.NDArray[np.float32]] = []

    def reference_pass() -> Iterator[RGBDFrame]:
        for frame in recording.frames(*used):  # type: ignore[misc]
            if g_start <= frame.index < g_stop:
                depths.append(frame.depth)
            yield frame

    if used is not None:
        image = mean_color(reference_pass())[0]
    else:
        image = _external_reference(Path(reference))  # type: ignore[arg-type]
    intr = recording.color_intrinsics
    if image.shape[:2] != (intr.height, intr.width):
        msg = (
            f"reference is {image.shape[1]}x{image.shape[0]}, the recording's color is "
            f"{intr.width}x{intr.height}"
        )
        raise SetupError(msg)
    if len(depths) < g_stop - g_start:
        depths = [frame.depth for frame in recording.frames(g_start, g_stop)]
    depth = average_depth(depths)
    try:
        geometry = scene_geometry(depth, intr)
    except GeometryError as err:
        raise SetupError(f"{recording.path}: {err}") from err
    return SceneSetup(reference=image, reference_frames=used, depth=depth, geometry=geometry)


@dataclass(frozen=True)
class Replay:
    """A recording opened for estimation: its scene set up, the span of frames to go through.

    ``span``: (start, stop) color frame indices, already cut to the recording.
    """

    recording: Recording
    scene: SceneSetup
    span: tuple[int, int]

    def frames(self, *, depth: bool = True) -> Iterator[RGBDFrame]:
        """The span's frames but the reference frames, which get no estimate. ``depth=False``
        does not decode the depth, which the per-frame estimate never reads."""
        skipped = self.scene.skipped
        for frame in self.recording.frames(*self.span, depth=depth):
            if frame.index not in skipped:
                yield frame

    def __len__(self) -> int:
        """How many frames :meth:`frames` yields."""
        (start, stop), skipped = self.span, self.scene.skipped
        return stop - start - len(range(max(start, skipped.start), min(stop, skipped.stop)))


@contextmanager
def open_replay(
    path: str | Path,
    *,
    frames: Span | None = None,
    reference_frames: Span | None = None,
    reference: str | Path | None = None,
    geometry_frames: Span | None = None,
    color_topic: str | None = None,
    depth_topic: str | None = None,
    estimated: bool = True,
) -> Iterator[Replay]:
    """The recording at ``path`` open, its span ``frames`` (``--frames``, default all) cut
    to it and its scene prepared (:func:`prepare_scene`), in that order so a span that
    selects nothing fails before the set-up; with ``estimated``, reference frames that
    leave nothing of the span to estimate are an error too. Raises :class:`SetupError` and
    :class:`~lightest.recordings.RecordingError`."""
    with open_recording(path, color_topic=color_topic, depth_topic=depth_topic) as recording:
        span = clamp_span(frames or (0, None), len(recording), "--frames")
        scene = prepare_scene(
            recording,
            reference_frames=reference_frames,
            reference=reference,
            geometry_frames=geometry_frames,
        )
        replay = Replay(recording, scene, span)
        if estimated and len(replay) == 0:
            skipped = scene.skipped
            msg = (
                f"{recording.path}: the reference frames {skipped.start}:{skipped.stop} leave "
                f"no frame to estimate in {span[0]}:{span[1]} (the recording has "
                f"{len(recording)} frames)"
            )
            raise SetupError(msg)
        yield replay


def _external_reference(path: Path) -> npt.NDArray[np.float32]:
    """The reference of ``--reference``: an image file, or the mean of a recording."""
    if path.is_file() and path.suffix.lower() in IMAGE_SUFFIXES:
        return load_reference_image(path)
    with open_recording(path) as other:
        if len(other) == 0:
            msg = f"{path}: the reference recording has no frames"
            raise SetupError(msg)
        return mean_color(other.frames())[0]
