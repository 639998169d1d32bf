"""The run log's table: rows gathered from their parts, split back into named arrays."""

import numpy as np
import pytest

from coop_pin import log
from coop_pin.log import LogBuffer


@pytest.fixture(params=["compiled", "numpy"])
def gather(request, monkeypatch):
    """Each test of the table runs with the compiled gather and with numpy's concatenate."""
    if request.param == "numpy":
        monkeypatch.setattr(log, "gather", None)
    elif log.gather is None:
        pytest.skip("the log kernel is not compiled")
    return request.param


def test_rows_hold_their_parts_in_order(rng, gather):
    buffer = LogBuffer(3, {"t": (), "a": (2,), "b": (2, 3)})
    rows = [[rng.normal(size=1), rng.normal(size=2), rng.normal(size=6)] for _ in range(2)]
    for parts in rows:
        row = buffer.write(parts)
        assert np.array_equal(row, np.concatenate(parts))
    arrays = buffer.arrays()
    assert arrays["b"].shape == (2, 2, 3)
    assert np.array_equal(arrays["b"][1], rows[1][2].reshape(2, 3)) and np.array_equal(
        arrays["t"], [r[0][0] for r in rows]
    )


def test_a_part_of_another_type_or_layout_is_copied_as_numpy_would(rng, gather):
    buffer = LogBuffer(1, {"a": (3,), "b": (2,)})
    strided = rng.normal(size=6)[::2]
    row = buffer.write([strided, np.array([1, 2], dtype=np.int32)])
    assert np.array_equal(row, np.concatenate([strided, [1.0, 2.0]]))


@pytest.mark.skipif(log.gather is None, reason="the log kernel is not compiled")
def test_parts_that_do_not_fill_the_row_are_refused():
    buffer = LogBuffer(1, {"a": (3,)})
    with pytest.raises(ValueError, match="the parts have 2 entries, the row 3"):
        buffer.write([np.zeros(2)])
    with pytest.raises(ValueError, match="more than the row's 3 entries"):
        buffer.write([np.zeros(2), np.zeros(2)])
