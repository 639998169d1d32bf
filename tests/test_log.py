"""The run log's table: rows gathered from their parts, split back into named arrays."""

import numpy as np
import pytest

from coop_pin.log import LogBuffer


def test_rows_hold_their_parts_in_order(rng):
    buffer = LogBuffer(3, {"t": (), "a": (2,), "b": (2, 3)})
    rows = [[rng.normal(size=1), rng.normal(size=2), rng.normal(size=6)] for _ in range(2)]
    for k, parts in enumerate(rows):
        squares = buffer.write(parts)
        row = buffer._rows[k]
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


def test_a_sample_with_a_nan_has_no_finite_sum():
    buffer = LogBuffer(2, {"a": (3,)})
    assert np.isfinite(buffer.write([np.array([1.0, 2.0, 3.0])]))
    assert not np.isfinite(buffer.write([np.array([1.0, np.nan, 3.0])]))
