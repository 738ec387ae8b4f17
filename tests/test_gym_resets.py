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
    qpos, qvel = jax.jit(jax.vmap(ours.initial_qpos_qvel))(jax.random.split(jax.random.PRNGKey(0), n))
    mine = np.concatenate([np.asarray(qpos), np.asarray(qvel)], axis=1)
    theirs = []
    for seed in range(n):
        ref.reset(seed=seed)
        theirs.append(np.concatenate([ref.data.qpos, ref.data.qvel]))
    theirs = np.array(theirs)
    spread = theirs.std(axis=0) + 1e-9
    # means within 5 standard errors, standard deviations within 10%
    np.testing.assert_array_less(np.abs(mine.mean(axis=0) - theirs.mean(axis=0)), 5 * spread / np.sqrt(n) + 1e-7)
    np.testing.assert_allclose(mine.std(axis=0), theirs.std(axis=0), rtol=0.1, atol=1e-7)


def test_reset_starts_from_those_positions_and_velocities_with_gymnasiums_first_observation():
    """The reset state is the noise's (qpos, qvel) with everything derived from it, and its observation is what
    Gymnasium's reset returns from the same (qpos, qvel)."""
    ours, ref = gym_tasks.GymTask("Hopper-v4"), gym.make("Hopper-v4").unwrapped
    key = jax.random.PRNGKey(3)
    state = jax.jit(ours.reset)(key)
    qpos, qvel = ours.initial_qpos_qvel(key)
    np.testing.assert_array_equal(state.pipeline_state.qpos, qpos)
    np.testing.assert_array_equal(state.pipeline_state.qvel, qvel)
    ref.reset(seed=0)
    ref.set_state(np.asarray(qpos, np.float64), np.asarray(qvel, np.float64))
    np.testing.assert_allclose(state.obs, ref._get_obs(), atol=1e-6)
    assert float(state.reward) == 0.0 and float(state.done) == 0.0
