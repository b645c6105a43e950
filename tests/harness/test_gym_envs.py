"""Every scenario is a gymnasium env that passes check_env and is deterministic per seed."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from harness.gym_env import ENV_PREFIX, MAX_TRACKS, register_envs
from scenarios.registry import scenario_names

ENV_IDS = register_envs()


def test_every_library_scenario_is_registered():
    assert ENV_IDS == [ENV_PREFIX + n for n in scenario_names()]


@pytest.mark.parametrize("env_id", ENV_IDS, ids=lambda i: i.removeprefix(ENV_PREFIX))
def test_check_env(env_id):
    env = gym.make(env_id)
    with warnings.catch_warnings():
        # expected: the action is in m/s^2 (not [-1, 1]) and positions are unbounded
        warnings.simplefilter("ignore", UserWarning)
        check_env(env.unwrapped)
    env.close()


def rollout(env_id, seed, steps=12):
    env = gym.make(env_id)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rewards = []
    for k in range(steps):
        obs, reward, terminated, truncated, _ = env.step(np.array([0.5 - 0.1 * k], np.float32))
        out.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            break
    env.close()
    return np.stack(out), np.array(rewards)


@pytest.mark.parametrize("env_id", ENV_IDS, ids=lambda i: i.removeprefix(ENV_PREFIX))
def test_same_seed_same_episode(env_id):
    obs_a, rew_a = rollout(env_id, 5)
    obs_b, rew_b = rollout(env_id, 5)
    assert obs_a.shape[1:] == (MAX_TRACKS, 6)
    assert np.array_equal(obs_a, obs_b) and np.array_equal(rew_a, rew_b)


def test_different_seeds_give_different_radar_noise():
    obs_a, _ = rollout(ENV_IDS[0], 1)
    obs_b, _ = rollout(ENV_IDS[0], 2)
    assert not np.array_equal(obs_a, obs_b)


@pytest.mark.parametrize(("kwargs", "message"), [
    (dict(seed=-1), "the 'seed' parameter of AccHarnessEnv.reset must be an int >= 0 or None; "
                    "got -1"),
])
def test_seed_is_validated(kwargs, message):
    env = gym.make(ENV_IDS[0]).unwrapped
    with pytest.raises(ValueError) as info:
        env.reset(**kwargs)
    assert str(info.value) == message


def test_oracle_is_not_a_perception_policy():
    with pytest.raises(ValueError, match="the 'policy' parameter of AccHarnessEnv"):
        gym.make(ENV_IDS[0], policy="oracle")
