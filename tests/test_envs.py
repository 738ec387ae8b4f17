"""The env layer: auto-reset keeps termination and truncation apart and reports the true last observation."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ppn_jax import envs


def test_truncation_reports_the_true_last_observation_and_resets():
    env = envs.make_env("toy_balance")
    state = envs.reset(env, jax.random.PRNGKey(0), 3)
    # action -x holds x' = x + 0.1 (x - x) = x: the point stays put and never terminates
    step = jax.jit(lambda s, k: envs.step(env, s, -s.obs, k, episode_length=4))
    for i in range(4):
        before = state.obs
        state, result = step(state, jax.random.PRNGKey(i + 1))
    assert bool(jnp.all(result.truncated)) and not bool(jnp.any(result.terminated))
    np.testing.assert_allclose(result.next_obs, before)  # the true last observation, not the reset one
    assert not np.allclose(state.obs, before)  # the envs were reset with fresh random states
    np.testing.assert_array_equal(result.finished_length, [4, 4, 4])
    np.testing.assert_array_equal(state.steps, [0, 0, 0])


def test_termination_is_not_a_truncation_even_at_the_time_limit():
    env = envs.make_env("toy_balance")
    state = envs.reset(env, jax.random.PRNGKey(0), 2)
    push = jnp.ones((2, 2))
    flags = []
    for i in range(40):
        state, result = envs.step(env, state, push, jax.random.PRNGKey(i), episode_length=1000)
        flags.append((bool(result.terminated[0]), bool(result.truncated[0])))
        if result.terminated[0]:
            break
    assert flags[-1] == (True, False)
    assert result.finished_return[0] > 0 and result.finished_length[0] == len(flags)
    # a termination on the time limit's step is still a termination
    state = envs.reset(env, jax.random.PRNGKey(0), 2)
    state = state.replace(steps=jnp.full((2,), 999), inner=state.inner.replace(
        pipeline_state=jnp.full((2, 2), 0.99), obs=jnp.full((2, 2), 0.99)))
    _, result = envs.step(env, state, push, jax.random.PRNGKey(0), episode_length=1000)
    assert bool(jnp.all(result.terminated)) and not bool(jnp.any(result.truncated))


@pytest.mark.parametrize("task", ["swimmer", "inverted_pendulum"])
def test_mjx_task_steps_with_a_stable_compiled_type(task):
    """Real MJX: reset and step compile once; a stepped state has the reset state's types (no weak types)."""
    env = envs.make_env(task)
    state = envs.reset(env, jax.random.PRNGKey(0), 2)
    action = jnp.zeros((2, env.action_size))
    step = jax.jit(lambda s, k: envs.step(env, s, action, k, episode_length=1000))
    next_state, result = step(state, jax.random.PRNGKey(1))
    def types(tree):
        return [(x.dtype, x.shape, x.weak_type) for x in jax.tree.leaves(tree)]

    assert types(state) == types(next_state)
    assert result.next_obs.shape == (2, env.observation_size)
    assert np.all(np.isfinite(result.reward))
    if task == "swimmer":
        assert env.observation_size == 8 and env.action_size == 2
