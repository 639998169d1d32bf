"""A controller of your own in coop-pin's loop, log, metrics, figures and playback.

`ComputedTorque` knows the robot only as it believes it (the nominal model, 1/0.7 times the true
masses) and has no velocity sensor: it differentiates its encoders. Any object with `name`,
`reset`, `update`, `log_layout` and `log_values` (`coop_pin.Controller`) runs the same way.
Run: python examples/own_controller.py [run_folder]
"""

import dataclasses
import sys
import tempfile

import numpy as np
import pinocchio as pin

import coop_pin as cp
from coop_pin.control.belief import scaled_model


class ComputedTorque:
    """tau = M(q) (ddq_d + Kp e + Kd de) + h(q, dq) - J' lambda_d on the believed model."""

    def __init__(self, robot, task_axes, stiffness=400.0, damping=40.0, period=1e-3):
        self.name, self.robot, self.axes = robot.name, robot, list(task_axes)
        self.data = robot.model.createData()
        self.Kp, self.Kd, self.dt = stiffness, damping, period
        self.q_last, self.dq = None, np.zeros(robot.nq)

    def reset(self, q, t=0.0):
        """Start at encoder reading q, at rest."""
        self.q_last, self.dq = np.array(q, dtype=float), np.zeros(self.robot.nq)

    def update(self, q, wrench, desired, *, frame="world", t=None):
        """The torque from this sample's encoders (the wrench is not fed back)."""
        model, data, frame_id = self.robot.model, self.data, self.robot.grasp_frame_id
        self.dq = 0.8 * self.dq + 0.2 * (q - self.q_last) / self.dt  # filtered difference
        self.q_last = np.array(q, dtype=float)
        acceleration = desired.ddq + self.Kp * (desired.q - q) + self.Kd * (desired.dq - self.dq)
        M = pin.crba(model, data, q)
        h = pin.nonLinearEffects(model, data, q, self.dq)
        pin.computeJointJacobians(model, data, q)
        J = pin.getFrameJacobian(model, data, frame_id, pin.LOCAL_WORLD_ALIGNED)[self.axes]
        return M @ acceleration + h - J.T @ desired.force  # [N m]

    def log_layout(self):
        """The log keeps the velocity estimate."""
        return {"dq_estimate": (self.robot.nq,)}

    def log_values(self):
        """The velocity estimate of the last update."""
        return [self.dq.copy()]


def main(folder: str) -> cp.RunSummary:
    """Section V with `ComputedTorque` on every robot, written to a run folder."""
    scene = cp.build_scene(cp.load_scene_spec("paper"))
    experiment = cp.scene_experiment(scene, cp.ExperimentConfig(duration=3.0))
    nominal = cp.Belief().parameter_scale  # the controllers believe the nominal model
    experiment.controllers = []
    for i, robot in enumerate(scene.robots):
        believed = dataclasses.replace(robot, model=scaled_model(robot.model, nominal))
        controller = ComputedTorque(believed, scene.grasps[i].task_axes)
        start = scene.robot_q_index[i]
        controller.reset(experiment.plant.q[start : start + robot.nq])
        experiment.controllers.append(controller)
    return cp.run_experiment(experiment, folder)  # trajectory.npz, metrics.json, figures


if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp()
    summary = main(out)
    m = summary.metrics
    print(f"{summary.status}: wrote {summary.folder}")
    print(f"object position error at the end {m['object_position_error_final']:.3g} m")
    print(f"robot1 force error at the end {m['robots']['robot1']['force_error_final']:.3g} N")
