"""The same per-robot controllers on another simulator: MuJoCo (pip install coop-pin[mujoco]).

The controllers are built from the scene alone (`make_controllers`); MuJoCo's model is built
from the same scene (`MujocoPlant`: `connect` equalities for the point grasps, stiff solver
settings, contacts off). The loop is the one of closed_loop.py; only the plant differs.
Run: python examples/mujoco_plant.py [duration_s]
"""

import sys

import numpy as np

import coop_pin as cp
from coop_pin.control.factory import ControllerConfig
from coop_pin.desired.motion import desired_signals, initial_state
from coop_pin.plant.mujoco import MujocoConfig


def mujoco_loop(duration: float = 6.0, period: float = 1e-3) -> dict[str, np.ndarray]:
    """Section V on MuJoCo for `duration` [s]: time, object position, its desired, residual."""
    scene = cp.build_scene(cp.load_scene_spec("paper"))
    desired = desired_signals(scene)
    q0, v0 = initial_state(scene, desired, (0.03, -0.03, 0.05), redundant_offset=0.05)
    controllers = cp.make_controllers(scene, ControllerConfig.for_scene(scene), q0)
    plant = cp.MujocoPlant(scene, MujocoConfig(integrator="RK4", dt=1e-3))
    plant.reset(q0, v0)  # Pinocchio's coordinates; the plant converts them
    log: dict[str, list] = {"t": [], "position": [], "position_d": [], "residual": []}
    for k in range(round(duration / period) + 1):
        t = k * period
        readings = plant.measure()  # after mj_forward: the wrench at this instant, world axes
        wanted = desired(t)
        torques = [
            c.update(m.q, m.wrench_in_world, d, t=m.t)  # [N m]
            for c, m, d in zip(controllers, readings, wanted, strict=True)
        ]
        truth = plant.ground_truth()
        log["t"].append(t)
        log["position"].append(truth.object_pose[:2])
        log["position_d"].append(desired.object_motion(t).q[:2])
        log["residual"].append(truth.residual_position.max())  # MuJoCo's grasps are soft
        plant.set_torques(torques)
        plant.advance(round(period / plant.dt))
    return {key: np.array(values) for key, values in log.items()}


if __name__ == "__main__":
    run = mujoco_loop(float(sys.argv[1]) if len(sys.argv) > 1 else 6.0)
    error = np.linalg.norm(run["position"] - run["position_d"], axis=1)
    print(f"object position error: start {error[0]:.3g} m, end {error[-1]:.3g} m")
    print(f"grasps open by at most {run['residual'].max():.2g} m")
