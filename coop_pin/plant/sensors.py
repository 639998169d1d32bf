"""What each robot measures: encoder positions and the wrist wrench (never a joint velocity).

Ideal by default; optionally encoder quantization (counts per revolution) and Gaussian noise on
both sensors, from a seeded generator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import validation
from ..errors import SceneError
from ..validation import reported_as


@dataclass(frozen=True)
class SensorConfig:
    """Sensor realism.

    Attributes:
        encoder_counts_per_revolution: Quantization of the joint encoders (None: ideal).
        encoder_noise: Standard deviation of encoder noise [rad].
        force_noise: Standard deviation of force-sensor noise [N] (and [N m] on moments).
        seed: Seed of the noise generator.
    """

    encoder_counts_per_revolution: int | None = None
    encoder_noise: float = 0.0
    force_noise: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        with reported_as(SceneError, "SensorConfig."):
            counts = self.encoder_counts_per_revolution
            if counts is not None:
                validation.integer(counts, "encoder_counts_per_revolution", at_least=1)
            validation.bounded(self.encoder_noise, "encoder_noise", at_least=0.0, unit="rad")
            validation.bounded(self.force_noise, "force_noise", at_least=0.0, unit="N")
            validation.integer(self.seed, "seed", at_least=0)


class Sensors:
    """Turns true joint positions and wrenches into readings (quantized, noisy if configured)."""

    def __init__(self, config: SensorConfig | None = None) -> None:
        self.config = config or SensorConfig()
        self.rng = np.random.default_rng(self.config.seed)
        counts = self.config.encoder_counts_per_revolution
        self._resolution = 2.0 * np.pi / counts if counts else 0.0
        self._realistic_encoders = bool(self._resolution or self.config.encoder_noise > 0)

    def encoders(self, q: np.ndarray) -> np.ndarray:
        """Encoder reading of true joint positions `q` (a new array)."""
        if not self._realistic_encoders:
            return q.copy()
        reading = q.copy()
        if self.config.encoder_noise > 0:
            reading += self.rng.normal(0.0, self.config.encoder_noise, q.shape)
        if self._resolution:
            reading = np.round(reading / self._resolution) * self._resolution
        return reading

    def force(self, wrench: np.ndarray) -> np.ndarray:
        """Force-sensor reading of a true wrench (a new array)."""
        if self.config.force_noise > 0:
            return wrench + self.rng.normal(0.0, self.config.force_noise, wrench.shape)
        return wrench.copy()
