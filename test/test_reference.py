"""The reference recognisers (gr_drl_ros.core.reference): hand-made poses with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gr_drl_ros.core import metrics as M
from gr_drl_ros.core.reference import (HeadingRecognizer, NearestGoalRecognizer, ReferenceConfig,
                                       REFERENCE_RECOGNIZERS)

GOALS = np.array([[4.0, 0.0], [0.0, 4.0], [-4.0, 0.0]])


def test_nearest_goal_and_its_posterior():
    rec = NearestGoalRecognizer(GOALS, ReferenceConfig(temperature=0.5))
    p = rec.update((3.0, 0.5, math.pi))  # facing away from G0, but nearest to it
    assert M.answer(p) == 0
    d = np.hypot(*(GOALS - [3.0, 0.5]).T)
    expect = np.exp(-d / 0.5) / np.exp(-d / 0.5).sum()
    np.testing.assert_allclose(p, expect)
    # equidistant from G0 and G1: a tie, so no answer
    assert M.answer(rec.update((1.0, 1.0, 0.0))) == M.NO_ANSWER


def test_heading_goal_ignores_distance():
    rec = HeadingRecognizer(GOALS)
    p = rec.update((3.5, 0.0, math.pi / 2))  # next to G0 but facing G1's way
    assert M.answer(p) == 1
    # facing -x from the origin: G2 straight ahead, G0 straight behind (pi off, not -pi)
    p = rec.update((0.0, 0.0, math.pi))
    c = rec.costs(np.array([[0.0, 0.0, math.pi]]))[0]
    np.testing.assert_allclose(c, [math.pi, math.pi / 2, 0.0], atol=1e-12)
    assert M.answer(p) == 2 and p[0] < p[1] < p[2]


@pytest.mark.parametrize("cls", list(REFERENCE_RECOGNIZERS.values()))
def test_online_equals_batch_and_reset(cls):
    rng = np.random.default_rng(0)
    poses = np.column_stack([rng.uniform(-5, 5, (20, 2)), rng.uniform(-np.pi, np.pi, 20)])
    rec = cls(GOALS, prior=[0.5, 0.3, 0.2])
    batch = rec.score_trajectory(poses)
    rec.reset()
    np.testing.assert_allclose(rec.posterior, [0.5, 0.3, 0.2])
    online = np.stack([rec.update(p) for p in poses])
    np.testing.assert_allclose(online, batch)
    np.testing.assert_allclose(batch.sum(1), 1.0)
    # a colder temperature sharpens the same ranking
    cold = rec.score_trajectory(poses, temperature=0.1)
    assert np.all(cold.max(1) >= batch.max(1) - 1e-12)


def test_bad_input_names_the_field():
    with pytest.raises(ValueError, match="temperature"):
        ReferenceConfig(temperature=0.0)
    with pytest.raises(ValueError, match="empty"):
        NearestGoalRecognizer(np.zeros((0, 2)))
    with pytest.raises(ValueError, match="prior"):
        HeadingRecognizer(GOALS, prior=[1.0, -1.0, 0.0])
    with pytest.raises(ValueError, match="pose must be 3 finite"):
        NearestGoalRecognizer(GOALS).update((0.0, float("nan"), 0.0))
