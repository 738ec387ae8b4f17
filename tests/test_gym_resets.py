"""The gym/ tasks' reset distributions against Gymnasium's: moments of qpos and qvel over many resets."""

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
jax = pytest.importorskip("jax")

from ppn_jax import gym_tasks  # noqa: E402


@pytest.mark.parametrize("name", gym_tasks.NAMES)
def test_reset_distribution_matches_gymnasium(name):
    ours, ref = gym_tasks.GymTask(name), gym.make(name).unwrapped
    n = 2000
    states = jax.jit(jax.vmap(ours.reset))(jax.random.split(jax.random.PRNGKey(0), n)).pipeline_state
    mine = np.concatenate([np.asarray(states.qpos), np.asarray(states.qvel)], axis=1)
    theirs = []
    for seed in range(n):
        ref.reset(seed=seed)
        theirs.append(np.concatenate([ref.data.qpos, ref.data.qvel]))
    theirs = np.array(theirs)
    spread = theirs.std(axis=0) + 1e-9
    # means within 5 standard errors, standard deviations within 10%
    np.testing.assert_array_less(np.abs(mine.mean(axis=0) - theirs.mean(axis=0)), 5 * spread / np.sqrt(n) + 1e-7)
    np.testing.assert_allclose(mine.std(axis=0), theirs.std(axis=0), rtol=0.1, atol=1e-7)
