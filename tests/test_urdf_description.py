"""The stdlib reading of a URDF agrees with urdfdom's model and with yourdfpy's parse."""

import logging
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from example_robot_data import getModelPath

from coop_pin.resources import shipped_urdfs
from coop_pin.urdf_checks import captured_c_stderr
from coop_pin.urdf_description import read_description

ROBOTS = Path(getModelPath("panda_description/urdf/panda.urdf"))
URDFS = sorted(ROBOTS.rglob("*.urdf")) + shipped_urdfs()


def _pinocchio_model(path: Path) -> pin.Model | None:
    """Pinocchio's model of the file, or None when urdfdom refuses it (two files of the set)."""
    with captured_c_stderr():
        try:
            return pin.buildModelFromUrdf(str(path))
        except ValueError:
            return None


def test_the_set_is_the_example_robots_and_the_shipped_files():
    assert len(URDFS) > 70 and {"panda", "planar_3r", "bar"} <= {p.stem for p in URDFS}


def test_every_link_mass_read_sums_to_the_total_mass_of_pinocchios_model():
    """urdfdom lumps fixed links into their parent body; the total mass is what both agree on."""
    refused = []
    for path in URDFS:
        model = _pinocchio_model(path)
        if model is None:
            refused.append(path.name)
            continue
        description = read_description(path, path.read_bytes())
        total = sum(link.mass for link in description.links)
        assert total == pytest.approx(sum(i.mass for i in model.inertias), rel=1e-12), path
    assert sorted(refused) == ["falcon.urdf", "ur3.urdf"]  # not valid URDF (urdfdom says why)


def test_links_and_joints_read_as_yourdfpy_reads_them():
    import yourdfpy

    logging.getLogger("yourdfpy").disabled = True
    compared = 0
    for path in URDFS:
        try:
            theirs = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False)
        except KeyError:  # ur3.urdf: a <robot> without a name
            continue
        ours = read_description(path, path.read_bytes())
        assert [link.name for link in ours.links] == [link.name for link in theirs.robot.links]
        for link, their_link in zip(ours.links, theirs.robot.links, strict=True):
            inertial = their_link.inertial
            assert (link.inertia is None) == (inertial is None), (path, link.name)
            if inertial is not None:
                assert link.mass == inertial.mass, (path, link.name)
                np.testing.assert_array_equal(link.inertia, inertial.inertia)
            meshes = [
                e.geometry.mesh.filename
                for e in (*their_link.visuals, *their_link.collisions)
                if e.geometry.mesh is not None
            ]
            assert list(link.meshes) == meshes, (path, link.name)
        assert [(j.name, j.type, j.child, j.mimic) for j in ours.joints] == [
            (j.name, j.type, j.child, None if j.mimic is None else j.mimic.joint)
            for j in theirs.robot.joints
        ], path
        compared += 1
    assert compared == len(URDFS) - 1
