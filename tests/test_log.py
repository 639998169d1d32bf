"""The run log's table: rows gathered from their parts, split back into named arrays."""

import numpy as np
import pytest

from coop_pin.log import LogBuffer


def test_rows_hold_their_parts_in_order(rng):
    buffer = LogBuffer(3, {"t": (), "a": (2,), "b": (2, 3)})
    rows = [[rng.normal(size=1), rng.normal(size=2), rng.normal(size=6)] for _ in range(2)]
    for k, parts in enumerate(rows):
        squares = buffer.write(parts)
        row = buffer.rows(k, k + 1)[0]
        assert np.array_equal(row, np.concatenate(parts))
        assert squares == pytest.approx(row.dot(row), rel=1e-15)
    arrays = buffer.arrays()
    assert arrays["b"].shape == (2, 2, 3)
    assert np.array_equal(arrays["b"][1], rows[1][2].reshape(2, 3)) and np.array_equal(
        arrays["t"], [r[0][0] for r in rows]
    )


def test_a_part_of_another_type_or_layout_is_copied_as_numpy_would(rng):
    buffer = LogBuffer(1, {"a": (3,), "b": (2,)})
    strided = rng.normal(size=6)[::2]
    buffer.write([strided, np.array([1, 2], dtype=np.int32)])
    assert np.array_equal(buffer.arrays()["a"][0], strided)
    assert np.array_equal(buffer.arrays()["b"][0], [1.0, 2.0])


def test_parts_that_do_not_fill_the_row_are_refused(rng):
    """Too few, too many, or a part of another size: numpy's error, and nothing counted."""
    parts = [rng.normal(size=n) for n in (1, 7, 6, 2, 3, 12)]
    for wrong in (parts[:-1], [*parts, np.ones(1)], [*parts[:-1], np.ones((3, 4))]):
        buffer = LogBuffer(1, {"a": (31,)})
        with pytest.raises(ValueError):
            buffer.write(wrong)
        assert buffer.count == 0


def test_a_sample_with_a_nan_has_no_finite_sum():
    buffer = LogBuffer(2, {"a": (3,)})
    assert np.isfinite(buffer.write([np.array([1.0, 2.0, 3.0])]))
    assert not np.isfinite(buffer.write([np.array([1.0, np.nan, 3.0])]))


def test_the_orientation_error_is_the_angle_of_log3_at_every_angle(rng):
    """object_errors' quaternion form equals |log3(R R_d')| from 1e-9 rad to near pi."""
    import pinocchio as pin

    from coop_pin.metrics import object_errors

    n = 400
    a = rng.normal(size=(n, 4))
    a /= np.linalg.norm(a, axis=1)[:, None]
    angles = np.geomspace(1e-9, 3.1, n)
    axes = rng.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    relative = [pin.Quaternion(pin.exp3(w * u)) for w, u in zip(angles, axes, strict=True)]
    b = np.array(
        [(pin.Quaternion(x[3], *x[:3]) * r).coeffs() for x, r in zip(a, relative, strict=True)]
    )
    b[::2] *= -1.0  # q and -q are one rotation
    pose = np.hstack([np.zeros((n, 3)), a])
    pose_d = np.hstack([rng.normal(size=(n, 3)), b])
    position, orientation = object_errors({"object.pose": pose, "object.pose_d": pose_d})
    np.testing.assert_allclose(position, np.linalg.norm(pose_d[:, :3], axis=1), rtol=1e-15)
    np.testing.assert_allclose(orientation, angles, rtol=1e-9, atol=1e-15)
    rotation = [pin.Quaternion(x[3], *x[:3]).matrix() for x in a]
    rotation_d = [pin.Quaternion(y[3], *y[:3]).matrix() for y in b]
    matrix = np.array(
        [np.linalg.norm(pin.log3(R @ Rd.T)) for R, Rd in zip(rotation, rotation_d, strict=True)]
    )
    np.testing.assert_allclose(orientation[angles > 1e-6], matrix[angles > 1e-6], rtol=1e-9)
