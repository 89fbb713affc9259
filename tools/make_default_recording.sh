#!/usr/bin/env bash
# Regenerates recordings/default, the embedded demo recording, with its exact ground truth
# (truth.json, masks.npz). Deterministic: the same seed gives the same files.
set -euo pipefail
cd "$(dirname "$0")/.."
exec .venv/bin/lightest synth --out recordings/default --format db3 --preset default --seed 0 --color-codec jpeg "$@"
