"""NavEnv is a gymnasium.Env: its spaces describe what it returns and it passes gymnasium's
own environment checker, on a fixed world and on the procedurally generated family."""

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from gr_drl_ros.training.nav_env import NavEnv
from sim_bridge.world_config import load_world
from sim_bridge.world_family import generate_world


@pytest.fixture(params=["train_world", "family"])
def env(request):
    if request.param == "family":
        e = NavEnv(generate_world(0), seed=0, max_steps=40, random_moving=True, layouts=generate_world,
                   near_wall_goals=0.5)
    else:
        e = NavEnv(load_world("train"), seed=0, max_steps=40, random_moving=True)
    yield e
    e.close()


def test_passes_gymnasium_env_checker(env):
    assert isinstance(env, gymnasium.Env)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a checker warning is a failure here
        check_env(env, skip_render_check=True)


def test_spaces_hold_every_observation_and_the_actor_range(env):
    assert env.action_space.shape == (2,) and env.action_space.dtype == np.float32
    np.testing.assert_array_equal(env.action_space.low, [-1, -1])
    np.testing.assert_array_equal(env.action_space.high, [1, 1])
    assert env.observation_space.shape == (env.state_spec.dim,)
    obs, _ = env.reset(seed=3)
    seen = [obs]
    rng = np.random.default_rng(0)
    for _ in range(60):
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        seen.append(obs)
        assert isinstance(r, float) and isinstance(term, bool) and isinstance(trunc, bool)
        if term or trunc:
            obs, _ = env.reset()
            seen.append(obs)
    assert all(env.observation_space.contains(o) for o in seen)


def test_same_seed_same_episode_and_family_layouts_change(env):
    a, _ = env.reset(seed=11)
    name_a = env.cfg.name
    b, _ = env.reset(seed=11)
    np.testing.assert_array_equal(a, b)
    env.reset(seed=12)
    if env.layouts is not None:
        assert env.cfg.name != name_a  # a new layout per reset


def test_reset_options_and_bad_options():
    cfg = load_world("test_map")
    e = NavEnv(cfg, seed=0)
    try:
        e.reset(seed=1, options={"goal": cfg.goals[1], "moving_count": 0})
        assert e.world.goal == cfg.goals[1]
        with pytest.raises(ValueError, match="unknown option"):
            e.reset(options={"gaol": cfg.goals[0]})
    finally:
        e.close()


def test_near_wall_goals_lie_near_walls():
    e = NavEnv(generate_world(5, "rooms"), seed=0, layouts=lambda s: generate_world(s, "rooms"),
               near_wall_goals=1.0)
    try:
        for s in range(5):
            e.reset(seed=s)
            g = e.world.goal
            assert not e.world.occupied(g.x, g.y, 0.05) and e.world.occupied(g.x, g.y, 0.45)
    finally:
        e.close()
