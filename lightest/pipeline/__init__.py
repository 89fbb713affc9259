"""The pipeline: one-time scene set-up, then per-frame estimates (ratio map, lights)."""
