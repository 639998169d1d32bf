"""How the playbacks draw a run (HTML and live alike): colours per robot, ghosts, arrows, camera.

Robot i draws in `robot_color(i)`: its measured force arrow solid in that colour, its desired
force arrow a wider translucent one of the same colour, its desired posture (q_d) a translucent
ghost of the same colour. The desired object is a translucent green ghost.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ...scene import Scene

ARROW_SCALE = 0.01  # [m/N]: a 40 N grasp force draws a 0.4 m arrow
GHOST_OPACITY = 0.3
OBJECT_GHOST_COLOR = (0.2, 0.85, 0.3, 0.35)
DESIRED_ARROW_OPACITY = 0.35
ROBOT_COLORS = ("#d62728", "#1f77b4", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf")


def robot_color(i: int) -> str:
    """The colour of robot i (hex), cycling through `ROBOT_COLORS`."""
    return ROBOT_COLORS[i % len(ROBOT_COLORS)]


def rgb(color: str) -> tuple[float, float, float]:
    """A hex colour as RGB in 0-1."""
    value = int(color.lstrip("#"), 16)
    return ((value >> 16) / 255.0, ((value >> 8) & 255) / 255.0, (value & 255) / 255.0)


def view_of(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """The scene root's transform and the camera position (meshcat's y-up camera node).

    meshcat's up axis is z and its orbit camera looks at the origin, so the root shifts the
    robots' centre to the origin. A planar scene is also turned by +90 degrees about x (world y
    up on the screen) and seen square on; a spatial one from the front (-y), a little above.
    The camera node is y-up: [x, up, toward the viewer] there is (x, -y, z) in the root.
    """
    points = [r.base_placement.translation for r in scene.robots]
    points.append(np.asarray(scene.spec.object.position, dtype=float))
    low, high = np.min(points, axis=0), np.max(points, axis=0)
    transform = np.eye(4)
    if scene.planar:
        centre = np.array([0.5 * (low[0] + high[0]), 0.5 * (low[1] + high[1]) + 0.3, 0.0])
        transform[:3, :3] = pin.utils.rotate("x", np.pi / 2)
        transform[:3, 3] = -transform[:3, :3] @ centre
        span = max(1.0, float(np.max(high - low)))
        return transform, np.array([0.0, 0.0, 1.4 * span])
    transform[:3, 3] = -0.5 * (low + high)
    span = max(0.8, float(np.max(high - low)))
    return transform, np.array([0.15 * span, 0.5 * span, 1.3 * span])
