"""The ground truth files of a synthetic recording: ``truth.json`` and ``masks.npz``.

``truth.json`` holds calibration, geometry and the per-frame lighting state; ``masks.npz``
holds the color-resolution masks as ``np.packbits`` along rows (compressed): ``plane``,
``occluder`` and ``labels`` (static), ``shadow`` (n_frames, H, W/8) and the per-light
visibility, stored once per distinct light position: ``visibility`` (K, H, W/8) with
``visibility_index`` (n_frames, n_lights) pointing into it. A pixel sees a light where it sees
at least half of it (:data:`~lightest.synth.render.SHADOW_FRACTION`) and is in shadow where it
sees less of a light that is on: for a lamp with a size, the umbra and the inner half of the
penumbra; for a point light, exactly its shadow.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from lightest.atomic import atomic_path
from lightest.interfaces import Extrinsics, Intrinsics
from lightest.recordings import RecordingError
from lightest.synth.layout import SceneLight
from lightest.synth.shapes import Occluder, ScenePlane
from lightest.synth.timeline import FrameState, Segment

if TYPE_CHECKING:
    import numpy.typing as npt

    from lightest.synth.render import SynthFrame
    from lightest.synth.scene import Scene

TRUTH_FILE = "truth.json"
MASKS_FILE = "masks.npz"
TRUTH_FORMAT = "lightest-synth-truth"
TRUTH_VERSION = 1


@dataclass(frozen=True)
class Truth:
    """Everything a synthetic recording is known to contain, masks unpacked.

    Masks are (H, W) bool at color resolution; ``shadow`` is (n_frames, H, W);
    ``labels`` is (H, W) int16: -1 no surface, 0 plane, k + 1 occluder k.
    """

    color: Intrinsics
    depth: Intrinsics
    depth_to_color: Extrinsics
    depth_units: float
    fps: float
    plane: ScenePlane
    occluders: tuple[Occluder, ...]
    lights: tuple[SceneLight, ...]
    segments: tuple[Segment, ...]
    frames: tuple[FrameState, ...]
    reference_frames: tuple[int, int]
    plane_mask: npt.NDArray[np.bool_]
    occluder_mask: npt.NDArray[np.bool_]
    labels: npt.NDArray[np.int16]
    shadow: npt.NDArray[np.bool_]
    visibility_masks: npt.NDArray[np.bool_]
    visibility_index: npt.NDArray[np.int32]
    recording: str | None
    seed: int | None
    config: dict[str, Any]

    def visibility(self, frame: int, light: int) -> npt.NDArray[np.bool_]:
        """(H, W) pixels whose surface point sees (at least half of) light ``light`` in frame
        ``frame``."""
        return self.visibility_masks[self.visibility_index[frame, light]]


class MaskRecorder:
    """Collects the per-frame masks of rendered frames, sharing repeated visibility masks."""

    def __init__(self, labels: npt.NDArray[np.int16]) -> None:
        self.labels = labels
        self.shadow: list[npt.NDArray[np.uint8]] = []
        self.index: list[list[int]] = []
        self._visibility: dict[tuple[int, bytes], int] = {}
        self._masks: list[npt.NDArray[np.uint8]] = []

    def add(self, frame: SynthFrame) -> None:
        self.shadow.append(np.packbits(frame.shadow, axis=-1))
        row = []
        for light, visible in zip(frame.state.lights, frame.visibility, strict=True):
            key = (light.id, np.asarray(light.position, dtype=np.float64).tobytes())
            if key not in self._visibility:
                self._visibility[key] = len(self._masks)
                self._masks.append(np.packbits(visible, axis=-1))
            row.append(self._visibility[key])
        self.index.append(row)

    def arrays(self) -> dict[str, npt.NDArray[Any]]:
        h, w = self.labels.shape
        packed_w = -(-w // 8)
        n_lights = len(self.index[0]) if self.index else 0
        return {
            "shape": np.array([h, w], dtype=np.int32),
            "labels": self.labels.astype(np.int16),
            "plane": np.packbits(self.labels == 0, axis=-1),
            "occluder": np.packbits(self.labels > 0, axis=-1),
            "shadow": np.array(self.shadow, dtype=np.uint8).reshape(-1, h, packed_w),
            "visibility": np.array(self._masks, dtype=np.uint8).reshape(-1, h, packed_w),
            "visibility_index": np.array(self.index, dtype=np.int32).reshape(-1, n_lights),
        }


def truth_dict(scene: Scene, *, recording: str | None = None) -> dict[str, Any]:
    """The ``truth.json`` object of ``scene``."""
    start, stop = scene.reference_frames
    return {
        "format": TRUTH_FORMAT,
        "version": TRUTH_VERSION,
        "recording": recording,
        "seed": scene.seed,
        "noise_seed": scene.noise_seed,
        "config": scene.config.to_dict(),
        "fps": scene.config.fps,
        "frame_count": len(scene.frames),
        "color_intrinsics": scene.color.to_dict(),
        "depth_intrinsics": scene.depth.to_dict(),
        "depth_to_color": scene.depth_to_color.to_dict(),
        "depth_units": scene.depth_units,
        "plane": scene.plane.to_dict(),
        "plane_material": scene.material.to_dict(),
        "occluders": [occluder.to_dict() for occluder in scene.occluders],
        "lights": [light.to_dict() for light in scene.lights],
        "reference_frames": [start, stop],
        "segments": [segment.to_dict() for segment in scene.segments],
        "frames": [frame.to_dict() for frame in scene.frames],
        "masks": MASKS_FILE,
    }


def write_truth(
    out_dir: Path, scene: Scene, masks: MaskRecorder, *, recording: str | None = None
) -> None:
    """Write ``truth.json`` and ``masks.npz`` into ``out_dir``, each atomically."""
    with atomic_path(out_dir / MASKS_FILE) as tmp, tmp.open("wb") as stream:
        # numpy's stubs check ``**`` arrays against ``allow_pickle`` too.
        np.savez_compressed(stream, **masks.arrays())  # type: ignore[arg-type]
    text = json.dumps(truth_dict(scene, recording=recording), indent=1)
    with atomic_path(out_dir / TRUTH_FILE) as tmp:
        tmp.write_text(text + "\n", encoding="utf-8")


def load_truth(directory: str | Path) -> Truth:
    """Read the truth of a ``lightest synth`` output folder. Raises :class:`RecordingError`."""
    directory = Path(directory)
    path = directory / TRUTH_FILE
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise RecordingError(path, f"cannot read ground truth ({err})") from err
    if not isinstance(data, dict) or data.get("format") != TRUTH_FORMAT:
        raise RecordingError(path, f"not a {TRUTH_FORMAT} file")
    if data.get("version") != TRUTH_VERSION:
        raise RecordingError(path, f"unsupported truth version {data.get('version')!r}")
    masks_path = directory / str(data.get("masks", MASKS_FILE))
    try:
        with np.load(masks_path) as npz:
            arrays = {name: npz[name] for name in npz.files}
        h, w = (int(v) for v in arrays["shape"])
        masks = {
            "plane_mask": _unpack(arrays["plane"], w),
            "occluder_mask": _unpack(arrays["occluder"], w),
            "labels": arrays["labels"].reshape(h, w),
            "shadow": _unpack(arrays["shadow"], w),
            "visibility_masks": _unpack(arrays["visibility"], w),
            "visibility_index": arrays["visibility_index"],
        }
    except (OSError, KeyError, ValueError) as err:
        raise RecordingError(masks_path, f"cannot read ground-truth masks ({err})") from err
    try:
        start, stop = data["reference_frames"]
        truth = Truth(
            color=Intrinsics.from_dict(data["color_intrinsics"]),
            depth=Intrinsics.from_dict(data["depth_intrinsics"]),
            depth_to_color=Extrinsics(
                data["depth_to_color"]["rotation"], data["depth_to_color"]["translation"]
            ),
            depth_units=float(data["depth_units"]),
            fps=float(data["fps"]),
            plane=ScenePlane.from_dict(data["plane"]),
            occluders=tuple(Occluder.from_dict(o) for o in data["occluders"]),
            lights=tuple(SceneLight.from_dict(light) for light in data["lights"]),
            segments=tuple(Segment.from_dict(s) for s in data["segments"]),
            frames=tuple(FrameState.from_dict(f) for f in data["frames"]),
            reference_frames=(int(start), int(stop)),
            recording=data.get("recording"),
            seed=data.get("seed"),
            config=data["config"],
            **masks,
        )
    except (KeyError, ValueError, TypeError) as err:
        raise RecordingError(path, f"malformed ground truth ({err!r})") from err
    if truth.shadow.shape[0] != len(truth.frames) or truth.labels.shape != (
        truth.color.height,
        truth.color.width,
    ):
        raise RecordingError(masks_path, "masks do not match the frames of truth.json")
    return truth


def _unpack(packed: npt.NDArray[np.uint8], width: int) -> npt.NDArray[np.bool_]:
    return np.unpackbits(packed, axis=-1, count=width).astype(bool)
