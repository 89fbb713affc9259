"""Writing a synthetic recording to disk: the recording itself, ``truth.json`` and ``masks.npz``."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from tqdm import tqdm

from lightest.recordings import (
    RECORDING_NAMES,
    WRITE_FORMATS,
    RecordingContent,
    SourceInfo,
    StampedImage,
    StreamInfo,
    write_recording,
)
from lightest.synth.render import Renderer
from lightest.synth.truth import TRUTH_FILE, MaskRecorder, write_truth

if TYPE_CHECKING:
    from collections.abc import Iterator

    from lightest.synth.scene import Scene


def source_info(scene: Scene) -> SourceInfo:
    """What the writers are told about the streams of ``scene``."""
    fps, count = scene.config.fps, len(scene.frames)
    return SourceInfo(
        format="synth",
        color=StreamInfo("color", "rgb8", scene.color, count, fps),
        depth=StreamInfo("depth", "z16", scene.depth, count, fps),
        depth_to_color=scene.depth_to_color,
        depth_units=scene.depth_units,
        device=dict(scene.device),
    )


def write_synth(
    out_dir: str | Path,
    scene: Scene,
    *,
    fmt: str = "db3",
    color_codec: str = "png",
    progress: bool = True,
) -> Path:
    """Render ``scene`` into ``out_dir``: the recording in format ``fmt`` (named as
    :data:`~lightest.recordings.writers.RECORDING_NAMES` says), ``truth.json`` and
    ``masks.npz``. Returns the recording's path.

    Each file is written atomically; the old truth goes first, so an interrupted run never
    leaves a truth describing another recording.
    """
    if fmt not in WRITE_FORMATS:
        msg = f"unknown recording format {fmt!r} (choose from {', '.join(WRITE_FORMATS)})"
        raise ValueError(msg)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / TRUTH_FILE).unlink(missing_ok=True)
    renderer = Renderer(scene)
    masks = MaskRecorder(renderer.labels)

    def pairs() -> Iterator[tuple[StampedImage, StampedImage]]:
        frames = tqdm(
            renderer.frames(),
            total=len(scene.frames),
            desc=f"lightest synth {fmt}",
            unit="frame",
            disable=not progress,
        )
        for frame in frames:
            masks.add(frame)
            yield (
                StampedImage(frame.timestamp, frame.color),
                StampedImage(frame.depth_timestamp, frame.depth),
            )

    path = out_dir / RECORDING_NAMES[fmt]
    write_recording(
        path, RecordingContent(source_info(scene), pairs()), fmt=fmt, color_codec=color_codec
    )
    if len(masks.shadow) != len(scene.frames):
        msg = f"the {fmt} writer took {len(masks.shadow)} of {len(scene.frames)} frames"
        raise RuntimeError(msg)
    write_truth(out_dir, scene, masks, recording=path.name)
    return path
