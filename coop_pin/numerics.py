"""Small numeric helpers that numpy has, without what numpy imports for them."""

from __future__ import annotations

import numpy as np


def median(values: np.ndarray) -> float:
    """`np.median` of a 1-D array, bit for bit, without importing `numpy.ma` (8-13 ms)."""
    ordered, middle = np.sort(values), values.size // 2
    if values.size % 2:
        return float(ordered[middle])
    return float((ordered[middle - 1] + ordered[middle]) / 2)
