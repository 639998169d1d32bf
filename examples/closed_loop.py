"""The paper's Section V closed loop written out: measure, update, apply the torques, step.

Each robot's controller sees only its encoder positions and its wrist wrench; the plant is
coop-pin's closed chain (Pinocchio). Run: python examples/closed_loop.py [duration_s]
"""

import sys

import numpy as np

import coop_pin as cp
from coop_pin.control.factory import ControllerConfig
from coop_pin.desired.knots import knot_plan
from coop_pin.desired.motion import desired_signals, initial_state


def closed_loop(duration: float = 6.0, period: float = 1e-3) -> dict[str, np.ndarray]:
    """Run Section V for `duration` [s]; return time, object pose, its desired, and torques."""
    scene = cp.build_scene(cp.load_scene_spec("paper"))
    desired = desired_signals(scene)  # the scene's [motion]: theory §4.3-4.5
    # the bar 3 cm, -3 cm, 0.05 rad off its desired pose, joint 3 0.05 rad off (theory §4.7)
    q0, v0 = initial_state(scene, desired, (0.03, -0.03, 0.05), redundant_offset=0.05)
    # the scene's gain policy; theta_hat(0) from the nominal model, a 43 % error
    controllers = cp.make_controllers(scene, ControllerConfig.for_scene(scene), q0)
    plant = cp.PinocchioPlant(scene)  # RK4, 1 ms steps
    plant.reset(q0, v0)
    samples = round(duration / period) + 1
    # each robot's q_d, p_d, lambda_d ... at every sample, before the loop: solved at knots 20 ms
    # apart and interpolated between them, the error checked (theory §4.9), as `coop-pin run` does
    plan = knot_plan(desired, period * np.arange(samples)).table
    log: dict[str, list] = {"t": [], "pose": [], "pose_d": [], "tau": []}
    steps = round(period / plant.dt)
    for k in range(samples):
        t = k * period
        readings = plant.measure()  # encoders and wrist wrenches now, old torques still held
        wanted = plan.row(k)  # the desired signals at t
        torques = [
            c.update(m.q, m.wrench_in_world, d, t=m.t)  # [N m]
            for c, m, d in zip(controllers, readings, wanted, strict=True)
        ]
        truth = plant.ground_truth()  # for the log only
        log["t"].append(t)
        log["pose"].append(truth.object_pose[:2])
        log["pose_d"].append(desired.object_motion(t).q[:2])
        log["tau"].append(np.concatenate(torques))
        plant.set_torques(torques)  # zero-order hold until the next sample
        plant.advance(steps)
    return {key: np.array(values) for key, values in log.items()}


if __name__ == "__main__":
    run = closed_loop(float(sys.argv[1]) if len(sys.argv) > 1 else 6.0)
    error = np.linalg.norm(run["pose"] - run["pose_d"], axis=1)
    print(f"object position error: start {error[0]:.3g} m, end {error[-1]:.3g} m")
