"""The env layer: auto-reset keeps termination and truncation apart and reports the true last observation."""

import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ppn_jax import Config, envs, make_train, rollout, tasks


def test_truncation_reports_the_true_last_observation_and_resets():
    env = tasks.make_env("toy_balance")
    state = envs.reset(env, jax.random.PRNGKey(0), 3)
    # action -x holds x' = x + 0.1 (x - x) = x: the point stays put and never terminates
    step = jax.jit(lambda s, k: envs.step(env, s, -s.obs, envs.fresh_states(env, k, 3), episode_length=4))
    for i in range(4):
        before = state.obs
        state, result = step(state, jax.random.PRNGKey(i + 1))
    assert bool(jnp.all(result.truncated)) and not bool(jnp.any(result.terminated))
    np.testing.assert_allclose(result.next_obs, before)  # the true last observation, not the reset one
    assert not np.allclose(state.obs, before)  # the envs were reset with fresh random states
    np.testing.assert_array_equal(result.finished_length, [4, 4, 4])
    np.testing.assert_array_equal(state.steps, [0, 0, 0])


def test_termination_is_not_a_truncation_even_at_the_time_limit():
    env = tasks.make_env("toy_balance")
    state = envs.reset(env, jax.random.PRNGKey(0), 2)
    push = jnp.ones((2, 2))
    flags = []
    for i in range(40):
        state, result = envs.step(env, state, push, envs.fresh_states(env, jax.random.PRNGKey(i), 2), 1000)
        flags.append((bool(result.terminated[0]), bool(result.truncated[0])))
        if result.terminated[0]:
            break
    assert flags[-1] == (True, False)
    assert result.finished_return[0] > 0 and result.finished_length[0] == len(flags)
    # a termination on the time limit's step is still a termination
    state = envs.reset(env, jax.random.PRNGKey(0), 2)
    state = state.replace(steps=jnp.full((2,), 999), inner=state.inner.replace(
        pipeline_state=jnp.full((2, 2), 0.99), obs=jnp.full((2, 2), 0.99)))
    _, result = envs.step(env, state, push, state.inner, episode_length=1000)
    assert bool(jnp.all(result.terminated)) and not bool(jnp.any(result.truncated))


def test_per_segment_resets_restart_ended_envs_from_the_segments_fresh_states():
    config = Config(task="toy_balance", num_envs=8, unroll_length=16, num_minibatches=2, episode_length=3,
                    reset_states="per_segment")
    trainer = make_train(config)
    state = trainer.init(jax.random.PRNGKey(0))
    pool = envs.fresh_states(trainer.env, jax.random.split(state.rollout.key)[0], 8)
    _, traj = rollout.collect(
        trainer.env, trainer.network, state.params, state.obs_stats, jnp.zeros(2), state.rollout, unroll_length=16,
        episode_length=3, gamma=0.99, obs_clip=10.0, reset_states="per_segment")
    # every episode is cut after 3 steps, so each env restarts at steps 3, 6, ... from its own entry of the pool
    restarts = traj.obs[3::3]
    np.testing.assert_allclose(restarts, np.broadcast_to(pool.obs, restarts.shape), rtol=1e-6)
    assert int(jnp.sum(traj.step.truncated)) == 8 * 5


def _step_by_step(env, net, params, obs_stats, log_std, carry, unroll_length, episode_length):
    """The every_step segment as a loop whose each step splits its keys, samples, makes that step's fresh states
    and steps: (actions, rewards, ended) [T, E, ...], the end state and key."""

    def one_step(loop, _):
        state, key = loop
        key, act_key, reset_key = jax.random.split(key, 3)
        action, _ = rollout.policy_action(net, params, obs_stats, state.obs, log_std, act_key, 10.0)
        state, result = envs.step(env, state, jnp.clip(action, -1.0, 1.0),
                                  envs.fresh_states(env, reset_key, state.steps.shape[0]), episode_length)
        return (state, key), (action, result.reward, result.terminated | result.truncated)

    (state, key), observed = jax.lax.scan(one_step, (carry.env_state, carry.key), None, length=unroll_length)
    return observed, state, key


@pytest.mark.parametrize("task", ["toy_balance", pytest.param("inverted_pendulum", marks=pytest.mark.full)])
def test_every_step_resets_give_each_ended_env_the_fresh_state_of_its_step(task):
    config = Config(task=task, num_envs=8, unroll_length=12, num_minibatches=2, episode_length=3)
    trainer = make_train(config)
    state = trainer.init(jax.random.PRNGKey(0))
    log_std = jnp.zeros(trainer.env.action_size)
    collect = jax.jit(lambda carry: rollout.collect(
        trainer.env, trainer.network, state.params, state.obs_stats, log_std, carry, unroll_length=12,
        episode_length=3, gamma=0.99, obs_clip=10.0, reset_states="every_step"))
    end, traj = collect(state.rollout)
    (actions, rewards, ended), reference_end, reference_key = jax.jit(lambda carry: _step_by_step(
        trainer.env, trainer.network, state.params, state.obs_stats, log_std, carry, 12, 3))(state.rollout)
    assert ended.sum() == 8 * 4  # every env restarted at steps 3, 6, 9 and 12
    np.testing.assert_array_equal(traj.step.terminated | traj.step.truncated, ended)
    np.testing.assert_array_equal(end.key, reference_key)  # the same keys, so the same fresh states and actions,
    # up to float rounding: XLA fuses a batched reset with its consumers otherwise than a reset per step
    np.testing.assert_allclose(traj.action, actions, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(traj.step.reward, rewards, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(end.env_state.obs, reference_end.obs, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("task", [pytest.param("swimmer", marks=pytest.mark.slow),
                                  pytest.param("inverted_pendulum", marks=pytest.mark.full)])
def test_mjx_task_steps_with_a_stable_compiled_type(task):
    """Real MJX: reset and step compile once; a stepped state has the reset state's types (no weak types)."""
    env = tasks.make_env(task)
    state = jax.jit(lambda k: envs.reset(env, k, 2))(jax.random.PRNGKey(0))  # as the trainer resets: compiled
    action = jnp.zeros((2, env.action_size))
    step = jax.jit(lambda s, k: envs.step(env, s, action, envs.fresh_states(env, k, 2), episode_length=1000))
    next_state, result = step(state, jax.random.PRNGKey(1))
    def types(tree):
        return [(x.dtype, x.shape, x.weak_type) for x in jax.tree.leaves(tree)]

    assert types(state) == types(next_state)
    assert result.next_obs.shape == (2, envs.observation_size(env))
    assert np.all(np.isfinite(result.reward))
    if task == "swimmer":
        assert envs.observation_size(env) == 8 and env.action_size == 2


def test_a_toy_run_imports_neither_brax_nor_mujoco():
    """So that a smoke run (and each of the test suite's toy commands) starts without their seconds of imports."""
    script = ("import sys, jax; from ppn_jax import Config, make_train, runner, evaluate, cli; "
              "make_train(Config(task='toy_balance', num_envs=4, num_minibatches=4)); "
              "print(sorted(m for m in ('brax', 'mujoco') if m in sys.modules))")
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip() == "[]"
