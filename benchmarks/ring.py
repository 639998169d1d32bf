"""m planar 3R arms (the paper's robot) around a regular m-gon plate: the scaling scenes.

Arm k stands 1.9 m from the plate's centre behind corner k (circumradius 0.577 m, as the built-in
three_arms scene), elbow posture as there; point grasps; a small motion with a 10 N tension.
"""

from __future__ import annotations

import math
from pathlib import Path

from coop_pin.scene.spec import GraspSpec, MotionSpec, ObjectSpec, RobotSpec, SceneSpec

CIRCUMRADIUS = 0.57735  # [m]
BASE_RADIUS = 1.9  # [m]
PLATE_MASS = 0.7  # [kg]


def _corner_angle(k: int, m: int) -> float:
    return math.pi / 2 + 2 * math.pi * k / m


def polygon_urdf(m: int) -> str:
    """A plate whose mass sits in m equal point masses at the corners, one grasp frame each."""
    izz = PLATE_MASS * CIRCUMRADIUS**2
    corners = "".join(
        f'<joint name="corner_{k + 1}_joint" type="fixed"><parent link="plate"/>'
        f'<child link="corner_{k + 1}"/><origin xyz="{CIRCUMRADIUS * math.cos(a):.6f} '
        f'{CIRCUMRADIUS * math.sin(a):.6f} 0" rpy="0 0 0"/></joint>'
        f'<link name="corner_{k + 1}"><visual><geometry><sphere radius="0.035"/></geometry>'
        "</visual></link>"
        for k, a in ((k, _corner_angle(k, m)) for k in range(m))
    )
    return (
        f'<?xml version="1.0"?><robot name="plate{m}"><link name="plate"><inertial>'
        f'<mass value="{PLATE_MASS}"/><inertia ixx="{izz / 2:.6f}" ixy="0" ixz="0" '
        f'iyy="{izz / 2:.6f}" iyz="0" izz="{izz:.6f}"/></inertial></link>{corners}</robot>'
    )


def ring_scene(m: int, folder: Path) -> SceneSpec:
    """The m-arm scene; writes its plate URDF into `folder`."""
    path = Path(folder) / f"plate{m}.urdf"
    path.write_text(polygon_urdf(m))
    robots = []
    for k in range(m):
        a = _corner_angle(k, m)
        inward = a + math.pi
        robots.append(
            RobotSpec(
                name=f"arm{k + 1}",
                source="planar_3r",
                grasp_frame="tool",
                base_position=(BASE_RADIUS * math.cos(a), BASE_RADIUS * math.sin(a), 0.0),
                posture=(inward + 0.848, -1.696, 0.0),
            )
        )
    return SceneSpec(
        name=f"ring{m}",
        robots=tuple(robots),
        object=ObjectSpec(source=str(path), root_joint="planar"),
        grasps=tuple(GraspSpec(f"arm{k + 1}", f"corner_{k + 1}", "point") for k in range(m)),
        gravity=(0.0, -9.81, 0.0),
        motion=MotionSpec(
            times=(0.0, 1.5), poses=((0.0, 0.0, 0.0), (0.05, 0.05, 0.1)), internal_force=10.0
        ),
    )
