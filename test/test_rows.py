"""Rows of an array taken without a copy (gr_drl_ros/core/rows.py), and scoring through them."""

from __future__ import annotations

import numpy as np
import pytest

from gr_drl_ros import paths
from gr_drl_ros.core.measures import score_batch
from gr_drl_ros.core.rows import Rows, consecutive, rows_of, take
from gr_drl_ros.core.td3 import load_policy

BASE = np.arange(60.0).reshape(12, 5)
INDEX = np.array([0, 2, 3, 7, 8, 11])


@pytest.mark.parametrize("key", [slice(None), slice(1, 4), slice(None, None, -2), 3, -1,
                                 np.array([4, 0, 0]), np.array([True, False, True, False, False, True]),
                                 (slice(1, 5), 2), (np.array([1, 2]), slice(None, 3))])
def test_rows_index_like_the_copy(key):
    rows, copy = Rows(BASE, INDEX), BASE[INDEX]
    np.testing.assert_array_equal(rows[key], copy[key])
    assert rows.shape == copy.shape and rows.ndim == 2 and rows.dtype == copy.dtype and len(rows) == 6
    np.testing.assert_array_equal(np.asarray(rows), copy)
    assert np.asarray(rows, dtype=np.float32).dtype == np.float32


def test_rows_of_never_copies_and_take_copies_only_scattered_rows():
    assert consecutive(np.array([3, 4, 5])) and consecutive(np.array([7]))
    assert not consecutive(np.array([3, 5])) and not consecutive(np.array([], int)) and not consecutive([5, 4])
    view = rows_of(BASE, np.array([2, 3, 4]))
    assert isinstance(view, np.ndarray) and np.shares_memory(view, BASE)
    lazy = rows_of(BASE, INDEX)
    assert isinstance(lazy, Rows) and lazy.base is BASE
    composed = rows_of(lazy, np.array([1, 3, 5]))  # rows 2, 7, 11 of BASE, still not copied
    assert isinstance(composed, Rows) and composed.base is BASE
    np.testing.assert_array_equal(np.asarray(composed), BASE[[2, 7, 11]])
    assert np.shares_memory(take(BASE, np.array([5, 6])), BASE)
    scattered = take(BASE, np.array([5, 9]))
    assert not np.shares_memory(scattered, BASE)
    np.testing.assert_array_equal(scattered, BASE[[5, 9]])


def test_scoring_through_rows_equals_scoring_the_copy():
    """score_batch gathers a Rows block by block: the scores of the rows it stands for."""
    policy = load_policy(paths.default_model())
    rng = np.random.default_rng(2)
    n = 3000  # more than one block of rows
    scans = rng.uniform(0.3, 6.0, (n + 500, policy.spec.beams))
    index = np.sort(rng.choice(n + 500, n, replace=False))
    poses = rng.uniform(-3, 3, (n, 3))
    prev, cmds = rng.uniform(0, 0.5, (n, 2)), rng.uniform(0, 0.5, (n, 2))
    goals = np.array([[2.0, 1.0], [-1.0, 3.0]])
    lazy = score_batch(policy, Rows(scans, index), poses, prev, cmds, goals, "maxutil")
    np.testing.assert_array_equal(lazy, score_batch(policy, scans[index], poses, prev, cmds, goals, "maxutil"))
