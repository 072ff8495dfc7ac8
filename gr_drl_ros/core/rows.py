"""Rows of an array, taken without copying them all at once.

A bag's laser rows are most of its data. Pairing picks the scan row of every observation;
copying those rows into a new array was, after the networks, the largest cost of the
bag-to-posteriors path (fresh memory), while the scoring reads them block by block anyway.
:class:`Rows` stands for ``base[index]`` and gathers a block only when it is indexed;
:func:`rows_of` composes indexes instead of copying. Anything that wants a plain array
(``np.asarray``) still gets one.
"""

from __future__ import annotations

import numpy as np


class Rows:
    """``base[index]`` (rows ``index`` of ``base``), gathered when indexed."""

    def __init__(self, base: np.ndarray, index: np.ndarray):
        self.base = base
        self.index = np.asarray(index, dtype=np.intp)

    @property
    def shape(self) -> tuple:
        return (len(self.index), *self.base.shape[1:])

    @property
    def ndim(self) -> int:
        return self.base.ndim

    @property
    def dtype(self):
        return self.base.dtype

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, key) -> np.ndarray:
        if isinstance(key, tuple):
            return self.base[self.index[key[0]]][(slice(None), *key[1:])]
        return self.base[self.index[key]]

    def __array__(self, dtype=None, copy=None) -> np.ndarray:
        a = self.base[self.index]
        return a if dtype is None else a.astype(dtype, copy=False)


def _as_slice(rows: np.ndarray):
    """The slice ``rows`` is when it is a non-empty run of consecutive row numbers, else None."""
    rows = np.asarray(rows)
    if rows.size and rows[-1] - rows[0] == rows.size - 1 and (rows.size == 1 or bool(np.all(np.diff(rows) == 1))):
        return slice(int(rows[0]), int(rows[-1]) + 1)
    return None


def consecutive(rows: np.ndarray) -> bool:
    """Whether ``rows`` is a non-empty run of consecutive row numbers."""
    return _as_slice(rows) is not None


def take(a: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """``a[rows]``: a view for consecutive rows, else a copy (for the small per-step arrays)."""
    run = _as_slice(rows)
    return a[rows] if run is None else a[run]


def rows_of(a, rows: np.ndarray):
    """``a[rows]`` without a copy: a view for consecutive rows, else :class:`Rows` (composed
    when ``a`` is one already); for the laser rows."""
    rows = np.asarray(rows)
    if isinstance(a, Rows):
        return Rows(a.base, a.index[rows])
    run = _as_slice(rows)
    return Rows(a, rows) if run is None else a[run]
