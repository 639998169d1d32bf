"""A plant of your own: five members with plain arrays (`coop_pin.Plant`), run by `cp.experiment`.

`FilteredSensors` is coop-pin's closed chain read through the sensors of a real arm: encoders of
2^16 counts a turn, and a wrist sensor behind a 100 Hz first-order low-pass filter. A driver of
real robots has the same members: `measure` reads the sensors, `set_torques` commands the
drives, `advance` waits for the next sample. `ground_truth` (optional) feeds the log's errors.
Run: python examples/own_plant.py [run_folder]
"""

import sys

import numpy as np

import coop_pin as cp


class FilteredSensors:
    """coop-pin's physics read through quantized encoders and a low-pass wrist sensor."""

    def __init__(self, scene: cp.Scene, cutoff: float = 100.0, period: float = 1e-3):
        self.physics = cp.PinocchioPlant(scene)
        self.alpha = 1.0 - np.exp(-2.0 * np.pi * cutoff * period)  # the filter, one sample
        self.count = 2.0 * np.pi / 2**16  # [rad], one encoder count

    t = property(lambda self: self.physics.t)  # [s]
    dt = property(lambda self: self.physics.dt)  # [s], the plant's step

    def reset(self, q: np.ndarray, v: np.ndarray) -> None:
        self.physics.reset(q, v)
        self.filtered = [m.wrench_in_world.copy() for m in self.physics.measure()]

    def measure(self) -> list[cp.RobotMeasurement]:
        readings = []
        for w, m in zip(self.filtered, self.physics.measure(), strict=True):
            w += self.alpha * (m.wrench_in_world - w)  # [N, N m], world axes
            q = np.round(m.q / self.count) * self.count  # [rad], whole counts
            readings.append(cp.RobotMeasurement(self.t, q, w.copy()))
        return readings

    def set_torques(self, torques: list[np.ndarray]) -> None:
        self.physics.set_torques(torques)  # [N m]

    def advance(self, steps: int = 1) -> None:
        self.physics.advance(steps)

    def ground_truth(self) -> cp.GroundTruth:
        return self.physics.ground_truth()


def main(folder: str):
    """Section V on `FilteredSensors`, written to a run folder (data, metrics, figures)."""
    scene = cp.build_scene(cp.load_scene_spec("paper"))
    experiment = cp.experiment(scene, duration=3.0, plant=FilteredSensors(scene))
    return cp.run_experiment(experiment, folder)  # metadata.json names the plant that ran


if __name__ == "__main__":
    summary = main(sys.argv[1] if len(sys.argv) > 1 else "runs/own_plant")  # replaced next time
    print(f"{summary.status}: wrote {summary.folder}")
    error = summary.metrics["object_position_error_final"]
    print(f"object position error at the end {error:.3g} m")
