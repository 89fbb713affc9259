"""Synthetic R200-like RGB-D recordings with exact lighting ground truth (``lightest synth``).

``generate_scene`` draws a scene (cameras, table, occluders, lights, timeline) from a seed;
``render`` turns it into frames in memory; ``write_synth`` writes a recording in any format of
:mod:`lightest.recordings.writers` with ``truth.json`` and ``masks.npz``; ``load_truth`` reads
those back.
"""

from __future__ import annotations

from lightest.synth.config import PRESETS, SceneConfig
from lightest.synth.outdoor import (
    OUTDOOR_PRESET,
    OutdoorConfig,
    generate_outdoor,
    load_outdoor,
    varied_outdoor,
    write_outdoor,
)
from lightest.synth.render import Renderer
from lightest.synth.scene import generate_scene
from lightest.synth.shapes import Occluder
from lightest.synth.timeline import FrameState, Segment
from lightest.synth.truth import Truth, load_truth
from lightest.synth.writer import source_info, write_synth

__all__ = [
    "OUTDOOR_PRESET",
    "PRESETS",
    "FrameState",
    "Occluder",
    "OutdoorConfig",
    "Renderer",
    "SceneConfig",
    "Segment",
    "Truth",
    "generate_outdoor",
    "generate_scene",
    "load_outdoor",
    "load_truth",
    "source_info",
    "varied_outdoor",
    "write_outdoor",
    "write_synth",
]
