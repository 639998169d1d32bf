"""What each robot measures: encoder positions and the wrist wrench (never a joint velocity).

Ideal by default; optionally encoder quantization (counts per revolution) and Gaussian noise on
both sensors, from a seeded generator (`SensorConfig`, a scene's `[sensors]` table).
"""

from __future__ import annotations

import numpy as np

from ..scene.spec import SensorConfig  # the scene's [sensors] table

__all__ = ["SensorConfig", "Sensors"]


class Sensors:
    """Turns true joint positions and wrenches into readings (quantized, noisy if configured)."""

    def __init__(self, config: SensorConfig | None = None) -> None:
        self.config = config or SensorConfig()
        self.rng = np.random.default_rng(self.config.seed)
        counts = self.config.encoder_counts_per_revolution
        self.resolution = 2.0 * np.pi / counts if counts else 0.0
        self._realistic_encoders = bool(self.resolution or self.config.encoder_noise > 0)

    def encoders(self, q: np.ndarray) -> np.ndarray:
        """Encoder reading of true joint positions `q` (a new array)."""
        if not self._realistic_encoders:
            return q.copy()
        reading = q.copy()
        if self.config.encoder_noise > 0:
            reading += self.rng.normal(0.0, self.config.encoder_noise, q.shape)
        if self.resolution:
            reading = np.round(reading / self.resolution) * self.resolution
        return reading

    def force(self, wrench: np.ndarray) -> np.ndarray:
        """Force-sensor reading of a true wrench (a new array)."""
        if self.config.force_noise > 0:
            return wrench + self.rng.normal(0.0, self.config.force_noise, wrench.shape)
        return wrench.copy()
