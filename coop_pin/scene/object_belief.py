"""The held object as the controllers believe it: a wrong mass, centre of mass or inertia.

The desired forces lambda_d (theory §4.5) come from the object's model; `believed_object_model`
gives the model they use: a copy of the true object's with the inertia of its one body (the root
link, with every link fixed to it merged in) replaced, by scaling the true one or by the inertia
of a belief URDF. The plant's model is never touched.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..errors import SceneError
from .build import ObjectModel, load_object
from .spec import ObjectSpec, check_object_belief


def scaled_inertia(
    inertia: pin.Inertia, mass_scale: float, com_offset: Sequence[float], inertia_scale: float
) -> pin.Inertia:
    """`inertia` with its mass scaled, its centre of mass moved and its rotational inertia scaled.

    Args:
        inertia: The true body inertia (in its joint's frame).
        mass_scale: Believed mass / true mass.
        com_offset: Believed minus true centre of mass, in the joint's frame [m].
        inertia_scale: Believed / true rotational inertia about the centre of mass.
    """
    return pin.Inertia(
        inertia.mass * mass_scale,
        inertia.lever + np.asarray(com_offset, dtype=float),
        inertia.inertia * inertia_scale,
    )


def believed_object_model(
    obj: ObjectModel,
    gravity: Sequence[float],
    mass_scale: float = 1.0,
    com_offset: Sequence[float] = (0.0, 0.0, 0.0),
    inertia_scale: float = 1.0,
    urdf: str = "",
) -> pin.Model:
    """A copy of the object's model with the believed inertia of its body.

    Args:
        obj: The true object (its model is copied, not changed).
        gravity: The scene's gravity, for a belief URDF's model [m/s^2].
        mass_scale: Believed mass / true mass.
        com_offset: Believed minus true centre of mass, in the object's root frame [m].
        inertia_scale: Believed / true rotational inertia about the centre of mass.
        urdf: A URDF of the object as believed: its inertia instead of the scaled true one.

    Raises:
        InvalidValue: A scale out of its bounds, or `urdf` beside a scale (`check_object_belief`).
        SceneError: The object has more than one body (it is rigid: it cannot).
    """
    check_object_belief(mass_scale, com_offset, inertia_scale, urdf)
    model = obj.model.copy()
    if model.njoints != 2:  # the universe and the root joint: fixed links are merged in
        raise SceneError(f"the object has {model.njoints - 1} bodies; a held object has one")
    if urdf.strip():
        spec = ObjectSpec(source=urdf, root_joint=obj.root_joint, name=obj.name)  # type: ignore[arg-type]
        model.inertias[1] = load_object(spec, tuple(gravity)).model.inertias[1].copy()  # type: ignore[arg-type]
    else:
        model.inertias[1] = scaled_inertia(model.inertias[1], mass_scale, com_offset, inertia_scale)
    return model


def is_exact(
    mass_scale: float, com_offset: Sequence[float], inertia_scale: float, urdf: str
) -> bool:
    """Whether these belief settings are the true object (no belief model is needed)."""
    return mass_scale == 1.0 and inertia_scale == 1.0 and not any(com_offset) and not urdf.strip()
