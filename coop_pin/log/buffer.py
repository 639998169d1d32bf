"""The log in memory: a preallocated table written one row per sample."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np


class LogBuffer:
    """A preallocated table, one row per sample, written in one call per sample.

    Args:
        samples: Number of rows.
        columns: Array name -> shape of one sample, in the order a row lists them.
    """

    def __init__(self, samples: int, columns: Mapping[str, tuple[int, ...]]) -> None:
        self._columns: list[tuple[str, slice, tuple[int, ...]]] = []
        start = 0
        for name, shape in columns.items():
            width = int(np.prod(shape, dtype=int))
            self._columns.append((name, slice(start, start + width), shape))
            start += width
        self._rows = np.full((samples, start), np.nan)
        self.count = 0

    def write(self, parts: list[np.ndarray]) -> float:
        """Append one row: the 1-D `parts` in the columns' order.

        Returns the row's sum of squares: finite exactly when every entry is (NaN and inf
        propagate), so that one number tells whether the sample is finite.
        """
        row = self._rows[self.count]
        np.concatenate(parts, out=row)
        self.count += 1
        return float(row.dot(row))

    @property
    def width(self) -> int:
        """Numbers per row (every column of one sample)."""
        return int(self._rows.shape[1])

    def span(self, name: str) -> slice | None:
        """The columns of array `name` in a row (one sample flattened), or None without it."""
        return next((part for column, part, _ in self._columns if column == name), None)

    def rows(self, start: int, stop: int) -> np.ndarray:
        """Rows start to stop (excluded) of the table, one per sample (a view)."""
        return self._rows[start:stop]

    def arrays(self) -> dict[str, np.ndarray]:
        """The rows written so far, split into the named arrays."""
        n = self.count
        return {
            name: self._rows[:n, part].reshape(n, *shape) for name, part, shape in self._columns
        }
