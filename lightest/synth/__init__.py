"""Synthetic R200-like RGB-D recordings with exact lighting ground truth (``lightest synth``).

``generate_scene`` draws a scene (cameras, table, occluders, lights, timeline) from a seed;
``render`` turns it into frames in memory; ``write_synth`` writes a recording in any format of
:mod:`lightest.recordings.writers` with ``truth.json`` and ``masks.npz``; ``load_truth`` reads
those back.
"""

from __future__ import annotations

from lightest.synth.config import PRESETS, SceneConfig
from lightest.synth.layout import SceneLight
from lightest.synth.render import Renderer, SynthFrame, render
from lightest.synth.scene import Scene, generate_scene
from lightest.synth.shapes import Occluder, ScenePlane
from lightest.synth.timeline import FrameState, LightState, Segment
from lightest.synth.truth import Truth, load_truth
from lightest.synth.writer import write_synth

__all__ = [
    "PRESETS",
    "FrameState",
    "LightState",
    "Occluder",
    "Renderer",
    "Scene",
    "SceneConfig",
    "SceneLight",
    "ScenePlane",
    "Segment",
    "SynthFrame",
    "Truth",
    "generate_scene",
    "load_truth",
    "render",
    "write_synth",
]
