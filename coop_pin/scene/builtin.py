"""The built-in scenes, by name."""

from __future__ import annotations

from collections.abc import Callable

from ..errors import SceneError
from .spec import GraspSpec, MotionSpec, ObjectSpec, RobotSpec, SceneSpec


def paper_scene() -> SceneSpec:
    """Section V of Sadati and Elhamifar (2005): two planar 3R robots pinning a bar's ends.

    Bases at (0, 0) and (2, 0); gravity 9.81 m/s^2 along -y; the bar starts at the desired pose at
    t = 0, x_d(0) = (1.25, 1, 0) (theory §4.3); elbows outward (4.4).
    """
    return SceneSpec(
        name="paper",
        description="Section V: two planar 3R robots carry a bar (pinned grasps at its ends)",
        robots=(
            RobotSpec(
                name="robot1",
                source="planar_3r",
                grasp_frame="tool",
                base_position=(0.0, 0.0, 0.0),
                posture=(1.823, -1.791, -0.032),
            ),
            RobotSpec(
                name="robot2",
                source="planar_3r",
                grasp_frame="tool",
                base_position=(2.0, 0.0, 0.0),
                posture=(0.786, 2.059, 0.296),
            ),
        ),
        object=ObjectSpec(source="bar", root_joint="planar", position=(1.25, 1.0, 0.0)),
        grasps=(
            GraspSpec(robot="robot1", object_frame="grasp_1", type="point"),
            GraspSpec(robot="robot2", object_frame="grasp_2", type="point"),
        ),
        gravity=(0.0, -9.81, 0.0),
        # the trajectory of theory §4.3, link 3 aligned with the bar (4.4), 40 N internal force
        motion=MotionSpec(
            kind="paper",
            internal_force=40.0,
            redundancy="align",
            align_offsets=(0.0, 3.141592653589793),
        ),
        gain_policy="paper",
    )


def panda_pair_scene() -> SceneSpec:
    """Two Franka Panda arms (fingers locked) facing each other, holding a 1 kg box by welds.

    The box is lifted 5 cm, shifted and turned (about 0.15 rad), then moved back through a second
    pose, with a 10 N internal tension between the grasps.
    """
    fingers = ("panda_finger_joint1", "panda_finger_joint2")
    posture = (0.0, -0.19, 0.0, -1.84, 0.0, 1.65, 0.785)
    return SceneSpec(
        name="panda_pair",
        description="two Panda arms holding a 1 kg box with weld grasps",
        robots=(
            RobotSpec(
                name="left",
                source="panda",
                grasp_frame="panda_hand_tcp",
                base_position=(-0.62, 0.0, 0.0),
                locked_joints=fingers,
                posture=posture,
            ),
            RobotSpec(
                name="right",
                source="panda",
                grasp_frame="panda_hand_tcp",
                base_position=(0.62, 0.0, 0.0),
                base_rpy=(0.0, 0.0, 3.141592653589793),
                locked_joints=fingers,
                posture=posture,
            ),
        ),
        object=ObjectSpec(source="box", root_joint="free", position=(0.0, 0.0, 0.4)),
        grasps=(
            GraspSpec(robot="left", object_frame="grasp_1", type="weld"),
            GraspSpec(robot="right", object_frame="grasp_2", type="weld"),
        ),
        gravity=(0.0, 0.0, -9.81),
        motion=MotionSpec(
            times=(0.0, 1.5, 3.0),
            poses=(
                (0.0, 0.0, 0.4, 0.0, 0.0, 0.0),
                (0.05, 0.05, 0.45, 0.0, 0.0, 0.15),
                (-0.03, -0.05, 0.42, 0.1, 0.0, -0.1),
            ),
            internal_force=10.0,
        ),
    )


def three_arms_scene() -> SceneSpec:
    """Three planar 3R arms (the paper's robot) holding a triangular plate by its corners.

    Bases 1.9 m from the plate's centre, behind each corner (one hangs from above); pinned
    (point) grasps; the plate moves and turns in the vertical plane with a 10 N internal tension.
    """
    bases = ((0.0, 1.9), (-1.645, -0.95), (1.645, -0.95))
    postures = ((-0.723, -1.696, 0.0), (1.372, -1.697, 0.0), (3.466, -1.697, 0.0))
    robots = tuple(
        RobotSpec(
            name=f"arm{i + 1}",
            source="planar_3r",
            grasp_frame="tool",
            base_position=(x, y, 0.0),
            posture=posture,
        )
        for i, ((x, y), posture) in enumerate(zip(bases, postures, strict=True))
    )
    return SceneSpec(
        name="three_arms",
        description="three planar 3R arms holding a triangular plate (point grasps)",
        robots=robots,
        object=ObjectSpec(source="triangle", root_joint="planar", position=(0.0, 0.0, 0.0)),
        grasps=tuple(GraspSpec(f"arm{i + 1}", f"corner_{i + 1}", "point") for i in range(3)),
        gravity=(0.0, -9.81, 0.0),
        motion=MotionSpec(
            times=(0.0, 1.5, 3.0, 4.5),
            poses=((0.0, 0.0, 0.0), (0.1, 0.1, 0.2), (-0.05, 0.0, -0.15), (0.0, 0.0, 0.0)),
            internal_force=10.0,
        ),
    )


BUILTIN_SCENES: dict[str, Callable[[], SceneSpec]] = {
    "paper": paper_scene,
    "panda_pair": panda_pair_scene,
    "three_arms": three_arms_scene,
}


def builtin_scene(name: str) -> SceneSpec:
    """Return the built-in scene `name`; raises `SceneError` listing the names."""
    try:
        return BUILTIN_SCENES[name]()
    except KeyError:
        raise SceneError(
            f"no built-in scene '{name}'; built-in scenes: {', '.join(sorted(BUILTIN_SCENES))}"
        ) from None
