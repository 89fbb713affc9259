"""The ratio maps ``lightest ratio`` writes: the light estimator's soft ratio by default, or
one of the voting schemes' own ratios.

The votes set a pixel to exactly 1 unless it is eps_L darker than most of its partners, so
the shadow of one light among two or three, the others still shining, is mostly 1 in their
maps. The estimator does not work on them but on the soft ratio (:mod:`lightest.ratio.shading`):
shading over the frame's lit level, which keeps those shadows below 1.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from lightest.pooling import block_pooling
from lightest.ratio.estimator import RatioConfig, RatioEstimator
from lightest.ratio.shading import ShadingConfig, ShadingSampler

if TYPE_CHECKING:
    import numpy as np
    import numpy.typing as npt

    from lightest.geometry import SceneGeometry
    from lightest.ratio.estimator import RatioMap

#: What each ``lightest ratio --variant`` writes, the default first.
MAP_VARIANTS: dict[str, str] = {
    "soft": "the light estimator's ratio, linear shading over the frame's lit level (fitted "
    "where the gain votes say lit), at most 1, keeping the shadows of weak lights",
    "paper": "Jiddi et al.'s votes (eqs. 2-3) on the frame's L*, a ratio of L*, exactly 1 "
    "unless eps_L darker than most same-albedo partners",
    "gain": "the paper's votes after the frame's exposure gain to the reference, a ratio in "
    "linear light, also exactly 1 unless eps_L darker",
    "ratio": "Wehrwein et al.'s ratio-of-ratios votes in linear light (exposure cancels; "
    "misses the shadows of weak lights)",
}
DEFAULT_MAP_VARIANT = next(iter(MAP_VARIANTS))
#: The soft map's lit level is fitted on every 16th sample, where the estimator's is on
#: every 4th: the map is the same to within 0.002 (p99 on a lights-suite recording) in
#: half the time (2.2-4.1 ms a frame against 3.8-7.4 in the ratio suite). The estimator
#: keeps 4: on three lights-suite recordings, 16 flipped a weak light's selection and
#: lowered precision and recall (seeds 26, 31, 43).
MAP_LEVEL_STRIDE = 16


class SoftRatioMaps:
    """Maps of the soft ratio, on every working sample, of the frames of one static scene.

    As :class:`~lightest.ratio.RatioEstimator` (same arguments, its ``config`` the votes'
    that find the lit samples; raises alike); ``shading``: the soft ratio's options
    (default: the estimator's but for the lit level, on every :data:`MAP_LEVEL_STRIDE`-th
    sample).
    """

    def __init__(
        self,
        geometry: SceneGeometry,
        reference: npt.NDArray[np.floating],
        *,
        config: RatioConfig | None = None,
        shading: ShadingConfig | None = None,
    ) -> None:
        self.ratio = RatioEstimator(geometry, reference, config=config)
        pooling = block_pooling(self.ratio.work_plane, 1)
        # The centre only scales the shading, which a map does not show.
        shading = shading or ShadingConfig(level_stride=MAP_LEVEL_STRIDE)
        self.sampler = ShadingSampler(self.ratio, pooling, 0, shading)

    def __call__(self, color: npt.NDArray[np.uint8], *, dense: bool = False) -> RatioMap:
        """The map of one (H, W, 3) uint8 RGB frame; ``dense``: matting-Laplacian fill."""
        return self.ratio.map_of(self.sampler.soft_ratio(color), color, dense=dense)


def ratio_maps(
    geometry: SceneGeometry,
    reference: npt.NDArray[np.floating],
    variant: str = DEFAULT_MAP_VARIANT,
    *,
    config: RatioConfig | None = None,
) -> SoftRatioMaps | RatioEstimator:
    """The maker of ``variant``'s maps (:data:`MAP_VARIANTS`), called with a frame as
    :class:`~lightest.ratio.RatioEstimator` is; ``config``: the votes' options (for
    ``soft``, its ``variant`` is the votes that find the lit samples). Raises
    ``ValueError`` for an unknown variant."""
    if variant not in MAP_VARIANTS:
        msg = f"unknown ratio map {variant!r} (choose from {', '.join(MAP_VARIANTS)})"
        raise ValueError(msg)
    config = config or RatioConfig()
    if variant == "soft":
        return SoftRatioMaps(geometry, reference, config=config)
    return RatioEstimator(geometry, reference, config=dataclasses.replace(config, variant=variant))
