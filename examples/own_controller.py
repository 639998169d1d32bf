"""A controller of your own: `reset` and `update` (`coop_pin.Controller`), run by `cp.experiment`.

`JointImpedance` holds each joint to its desired path with a spring and a damper, adds the
gravity of the robot's nominal model and the desired wrench through the grasp's Jacobian. It
has no velocity sensor: it differentiates its encoders over the true interval between samples.
The metrics and figures are the same as the paper's law gets.
Run: python examples/own_controller.py [figures_folder]
"""

import sys

import numpy as np
import pinocchio as pin

import coop_pin as cp


class JointImpedance:
    """tau = Kp (q_d - q) + Kd (dq_d - dq) + g(q) - J(q)' lambda_d, dq from the encoders."""

    def __init__(self, robot, task_axes, stiffness: float = 900.0, damping: float = 60.0):
        self.name, self.robot, self.axes = robot.name, robot, list(task_axes)
        self.data, self.Kp, self.Kd = robot.model.createData(), stiffness, damping

    def reset(self, q: np.ndarray, t: float = 0.0) -> None:
        self.q_last, self.t_last, self.dq = q.copy(), t, np.zeros_like(q)

    def update(self, q: np.ndarray, wrench: np.ndarray, desired, *, t: float) -> np.ndarray:
        if t > self.t_last:
            self.dq = (q - self.q_last) / (t - self.t_last)  # [rad/s]
        self.q_last, self.t_last = q.copy(), t
        model, data, frame = self.robot.model, self.data, self.robot.grasp_frame_id
        g = pin.computeGeneralizedGravity(model, data, q)  # [N m]
        J = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)[self.axes]
        spring = self.Kp * (desired.q - q) + self.Kd * (desired.dq - self.dq)
        return spring + g - J.T @ desired.force


def main(folder: str) -> dict:
    """Section V with `JointImpedance` on every robot: its metrics, its figures in `folder`."""
    scene = cp.build_scene(cp.load_scene_spec("paper"))
    mine = [JointImpedance(r, g.task_axes) for r, g in zip(scene.robots, scene.grasps, strict=True)]
    experiment = cp.experiment(scene, duration=3.0, controllers=mine)
    result = experiment.run()
    cp.draw_figures(experiment, result, folder)  # fig1_object.png, fig2_force.png, ...
    return experiment.metrics(result)


if __name__ == "__main__":
    metrics = main(sys.argv[1] if len(sys.argv) > 1 else "runs/own_controller")  # replaced later
    print(
        f"{metrics['status']}: object position error at the end "
        f"{metrics['object_position_error_final']:.3g} m"
    )
