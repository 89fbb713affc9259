"""What a synthetic scene is drawn from (:class:`SceneConfig`), and the named presets."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from lightest.synth.shapes import KINDS
from lightest.synth.textures import PICTURES, TEXTURES

#: Timeline segments, in recording order.
SEGMENTS = ("reference", "static", "move", "switch", "dim")
#: Paths of a light moving at a steady speed (:attr:`SceneConfig.move_path`).
MOVE_PATHS = ("arc", "line")


Range = tuple[float, float]


@dataclass(frozen=True, kw_only=True)
class SceneConfig:
    """Everything a scene is drawn from; ranges are sampled uniformly."""

    #: Shrinks both cameras (tests); 1 gives 640x480 color and 480x360 depth.
    scale: float = 1.0
    color_size: tuple[int, int] = (640, 480)
    depth_size: tuple[int, int] = (480, 360)
    color_focal_px: Range = (580.0, 620.0)
    #: Shorter focal length: the depth camera's wider field of view covers the color view.
    depth_focal_px: Range = (360.0, 380.0)
    #: Depth-to-color translation along x (m), as the R200's imager spacing.
    baseline_m: Range = (0.05, 0.06)
    #: Depth-to-color rotation, largest angle about each axis (degrees).
    misalignment_deg: float = 0.4

    #: Distance (m) from the color camera to the plane centre along its optical axis.
    plane_distance_m: Range = (0.8, 1.6)
    #: Angle of the optical axis below the plane's horizon (degrees).
    pitch_deg: Range = (35.0, 60.0)
    roll_deg: float = 4.0
    plane_size_m: tuple[float, float] = (2.0, 1.6)
    #: Brightness of the table's tint: the linear albedo of its brightest channel.
    table_albedo: Range = (0.35, 0.6)
    #: The table is its tint times a texture in [1 - contrast, 1].
    table_contrast: Range = (0.3, 0.5)
    #: Lowest channel of a drawn albedo (table, patches, occluders) over its highest, each
    #: drawn in [hue_floor, 1]: 1 is grey, near 0 strongly saturated colours.
    hue_floor: float = 0.55
    #: What the table, its patches and the occluders are textured with: photographs of
    #: :data:`~lightest.synth.textures.TEXTURES`, colour pictures of ``PICTURES``.
    textures: tuple[str, ...] = TEXTURES
    #: Printed pictures lying on the table (a photograph, a magazine page), [lo, hi] of them:
    #: one of ``PICTURES`` at full contrast on white paper each.
    prints: tuple[int, int] = (0, 0)

    occluders: int = 3
    occluder_kinds: tuple[str, ...] = KINDS
    occluder_size_m: Range = (0.05, 0.30)
    #: Chance that a box or cylinder is thin and tall instead: a pole, a bottle, a book on
    #: its edge (:data:`~lightest.synth.layout.THIN_M` wide, ``TALL_M`` high).
    thin_occluders: float = 0.0

    lights: int = 2
    #: Distance (m) of each light from the plane centre.
    light_distance_m: Range = (1.2, 3.0)
    #: Angle of the light above the plane as seen from the plane centre (degrees).
    light_elevation_deg: Range = (45.0, 80.0)
    #: Radius (m) of each light, drawn per light: a lamp of radius r > 0 is a sphere and casts
    #: soft shadows (:mod:`lightest.synth.render`); (0, 0) gives point lights. The radii are
    #: drawn after everything else, so a seed gives the same scene, noise included, at any
    #: radius; at (0, 0) nothing is drawn and the recording is that of a point-light scene.
    light_radius_m: Range = (0.0, 0.0)
    #: With two lights or more, one of them (drawn) takes this share of the lights'
    #: irradiance at the plane centre, the others sharing the rest as they would have: a
    #: weak light, whose shadows (where it alone is blocked) are faint. None: no light is
    #: made weak; nor is a scene's only light, which has the whole share.
    weak_light: Range | None = None
    #: Smallest azimuth difference between two lights (degrees), so their shadows differ.
    light_separation_deg: float = 50.0
    #: Tinted lights take a color temperature in ``cct_k``; otherwise they are white.
    tint: bool = True
    cct_k: Range = (2700.0, 6500.0)
    #: Share of the ambient in the total irradiance at the plane centre.
    ambient: Range = (0.15, 0.35)
    #: Mix of the ambient color towards a bluish sky (0 white, 1 an 8000-10000 K sky).
    ambient_tint: float = 0.4

    reference_frames: int = 10
    static_frames: int = 30
    move_frames: int = 30
    switch_frames: int = 15
    dim_frames: int = 15
    #: Amplitudes of the moving light's loop: azimuth and elevation (degrees).
    move_azimuth_deg: float = 50.0
    move_elevation_deg: float = 12.0
    #: Speed (m/s) of the moving light along ``move_path``, steadily away from its home for
    #: the whole segment (it is back home in the next one: a jump); None moves it around the
    #: loop above instead.
    move_speed_mps: float | None = None
    #: The way it goes at that speed: "arc", level about the plane centre, at its distance
    #: from it; "line", level and straight in a heading drawn per scene, so that its
    #: distance changes too (a lamp carried across the room).
    move_path: str = "arc"
    #: Lowest intensity factor of the dimmed light.
    dim_floor: float = 0.3

    fps: float = 30.0
    start_time_s: float = 0.0
    #: Depth timestamps lag color by this much (s), plus ``depth_jitter_s`` per frame.
    depth_delay_s: Range = (0.002, 0.008)
    depth_jitter_s: float = 0.0005

    #: Base linear exposure; the auto-exposure gain multiplies it.
    exposure: float = 0.75
    #: Strength of the auto-exposure wander: gain = exp(jitter * w), |w| <= 1 (0: fixed).
    exposure_jitter: float = 0.25
    #: Sensor noise of the color camera, sigma in 8-bit sRGB levels.
    color_noise: float = 1.5
    #: Linear radiance seen where no surface is (beyond the table).
    background: float = 0.03

    #: Depth noise sigma = ``depth_noise * z**2`` (m).
    depth_noise: float = 0.003
    #: Share of depth pixels dropped at random per frame.
    depth_dropout: float = 0.01
    #: Mean number of hole blobs per depth frame.
    depth_blobs: float = 3.0
    #: Depth is invalid where the view ray meets the surface more obliquely than this.
    depth_grazing_deg: float = 78.0
    depth_range_m: Range = (0.4, 4.0)
    #: Chance per frame that a pixel at a depth discontinuity takes an in-between depth.
    flying_pixels: float = 0.5
    #: Left-right IR imager spacing (m): points the right imager cannot see get no depth.
    ir_baseline_m: float = 0.07

    def __post_init__(self) -> None:
        checks = {
            "scale must be > 0": self.scale > 0,
            "lights must be 1-8": 1 <= self.lights <= 8,
            "occluders must be 0-8": 0 <= self.occluders <= 8,
            "reference_frames must be >= 0": self.reference_frames >= 0,
            "segment lengths must be >= 0": min(
                self.static_frames, self.move_frames, self.switch_frames, self.dim_frames
            )
            >= 0,
            "the recording needs at least one frame": self.frame_count > 0,
            "exposure_jitter must be >= 0": self.exposure_jitter >= 0,
            "dim_floor must be in [0, 1]": 0 <= self.dim_floor <= 1,
            "fps must be > 0": self.fps > 0,
            "move_speed_mps must be > 0": self.move_speed_mps is None or self.move_speed_mps > 0,
            f"move_path must be one of {', '.join(MOVE_PATHS)}": self.move_path in MOVE_PATHS,
            "a move along a line needs move_speed_mps": self.move_path != "line"
            or self.move_speed_mps is not None,
            "light_radius_m must be a range of radii >= 0": 0
            <= self.light_radius_m[0]
            <= self.light_radius_m[1],
            "table_albedo must be a range within [0, 1]": 0
            <= self.table_albedo[0]
            <= self.table_albedo[1]
            <= 1,
            "table_contrast must be a range within [0, 1]": 0
            <= self.table_contrast[0]
            <= self.table_contrast[1]
            <= 1,
            "hue_floor must be in [0, 1]": 0 <= self.hue_floor <= 1,
            "prints must be a range of counts >= 0": 0 <= self.prints[0] <= self.prints[1],
            "thin_occluders must be in [0, 1]": 0 <= self.thin_occluders <= 1,
            "weak_light must be a range of shares within (0, 1)": self.weak_light is None
            or 0 < self.weak_light[0] <= self.weak_light[1] < 1,
        }
        for message, ok in checks.items():
            if not ok:
                raise ValueError(message)
        unknown = set(self.occluder_kinds) - set(KINDS)
        if unknown or not self.occluder_kinds:
            msg = f"occluder kinds must be among {', '.join(KINDS)}"
            raise ValueError(msg)
        if not self.textures or set(self.textures) - set(TEXTURES + PICTURES):
            msg = f"textures must be among {', '.join(TEXTURES + PICTURES)}"
            raise ValueError(msg)

    @property
    def segment_lengths(self) -> dict[str, int]:
        return {
            "reference": self.reference_frames,
            "static": self.static_frames,
            "move": self.move_frames,
            "switch": self.switch_frames,
            "dim": self.dim_frames,
        }

    @property
    def area_lights(self) -> bool:
        """Whether the lights have a size (and the scene draws their radii)."""
        return self.light_radius_m[1] > 0

    @property
    def frame_count(self) -> int:
        return sum(self.segment_lengths.values())

    def replace(self, **changes: Any) -> SceneConfig:
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON object; ``light_radius_m`` only for area lights and the
        fields of :data:`_VARIETY` only away from their defaults, so the truth of a scene
        without them reads as it did before they were."""
        data = dataclasses.asdict(self)
        if not self.area_lights:
            del data["light_radius_m"]
        for name in _VARIETY:
            if getattr(self, name) == getattr(_PLAIN, name):
                del data[name]
        return data


#: The fields of the varied surfaces, occluders and lights (the varied preset), later than
#: the shipped recordings.
_VARIETY = (
    "table_albedo",
    "table_contrast",
    "hue_floor",
    "textures",
    "prints",
    "thin_occluders",
    "weak_light",
    "move_path",
)
_PLAIN = SceneConfig()


# The embedded recordings/default: short enough to ship, every segment present.
_DEFAULT = SceneConfig(
    reference_frames=6, static_frames=6, move_frames=8, switch_frames=6, dim_frames=6
)

#: Named configurations of ``lightest synth --preset``.
PRESETS: dict[str, SceneConfig] = {
    "default": _DEFAULT,
    # A longer recording with three tinted lights and five occluders.
    "demo": SceneConfig(lights=3, occluders=5),
    # One white light, one box, fixed exposure: the easiest case for an estimator.
    "easy": SceneConfig(
        lights=1, occluders=1, occluder_kinds=("box",), tint=False, exposure_jitter=0.0
    ),
    # The default recording under lamps of 0-3 cm radius: soft shadows, penumbrae up to
    # about 2 cm wide on the table.
    "soft": _DEFAULT.replace(light_radius_m=(0.0, 0.03)),
    # The soft recording as varied as the world: dark to bright, saturated and
    # photograph-like surfaces, one to three printed pictures, five occluders, thin and tall
    # ones among them, three lights, one of them weak (a share of 0.15-0.3).
    "varied": _DEFAULT.replace(
        light_radius_m=(0.0, 0.03),
        table_albedo=(0.03, 0.7),
        table_contrast=(0.3, 0.9),
        hue_floor=0.05,
        textures=TEXTURES + PICTURES,
        prints=(1, 3),
        occluders=5,
        thin_occluders=0.4,
        lights=3,
        weak_light=(0.15, 0.3),
    ),
}
