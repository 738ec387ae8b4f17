"""Evaluation episodes with the three action-selection modes of the paper's transition ablation.

- ``mpc``: the policy acts on the real observation every step (the usual behaviour).
- ``trajectory``: every d steps, encode the real observation and roll the core module forward d steps, each action
  drawn from the policy predicted at the predicted state; execute those d actions.
- ``repeat``: every d steps, draw one action from the policy and execute it d times.

A planner maps (params, normalised obs [E, O], log_std [A], key) to a plan of actions [E, d, A]; `run_episodes`
executes plans in the MJX task. All pure and jit-able.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ppn_jax import core, distribution, envs, normalize
from ppn_jax.networks import Network

MODES = ("mpc", "trajectory", "repeat")


def _draw(key, mean, log_std, deterministic: bool):
    return mean if deterministic else distribution.sample(key, mean, log_std)


def make_planner(mode: str, net: Network, depth: int, deterministic: bool) -> Callable:
    """The plan of the next `depth` actions (1 for mpc): (params, obs [E, O], log_std, key) -> [E, d, A]."""
    if mode == "mpc":

        def plan(params, obs, log_std, key):
            mean = net.policy_mean(params, net.encode(params, obs))
            return _draw(key, mean, log_std, deterministic)[:, None]

    elif mode == "repeat":

        def plan(params, obs, log_std, key):
            mean = net.policy_mean(params, net.encode(params, obs))
            action = _draw(key, mean, log_std, deterministic)
            return jnp.repeat(action[:, None], depth, axis=1)

    elif mode == "trajectory":
        if net.transition is None:
            raise ValueError("trajectory planning needs a network with a transition model (network 'ppn')")

        def plan(params, obs, log_std, key):
            state, actions = net.encode(params, obs), []
            for step_key in jax.random.split(key, depth):  # d calls of the core module per real observation
                mean = net.policy_mean(params, state)
                action = _draw(step_key, mean, log_std, deterministic)
                state = core.core_step(net, params, state, action).next_state
                actions.append(action)
            return jnp.stack(actions, axis=1)

    else:
        raise ValueError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}")
    return plan


class EpisodeResults(NamedTuple):
    returns: jax.Array  # [N] raw return of each env's first episode
    lengths: jax.Array  # [N]


class _EvalCarry(NamedTuple):
    env_state: envs.EnvState
    plan: jax.Array  # [N, d, A]
    alive: jax.Array  # [N] bool, first episode still running
    returns: jax.Array
    lengths: jax.Array
    key: jax.Array


def run_episodes(
    env,
    net: Network,
    params,
    obs_stats: normalize.RunningStats | None,
    log_std: jax.Array,
    key: jax.Array,
    *,
    mode: str = "mpc",
    depth: int = 1,
    num_episodes: int = 10,
    episode_length: int = 1000,
    deterministic: bool = False,
    obs_clip: float = 10.0,
) -> EpisodeResults:
    """Run `num_episodes` episodes in parallel from fresh resets; actions are clipped to [-1, 1] for the env.

    params: the network parameters; obs_stats: the frozen observation statistics (None: no normalisation).
    """
    horizon = 1 if mode == "mpc" else depth
    planner = make_planner(mode, net, horizon, deterministic)
    log_std = jnp.broadcast_to(log_std, (env.action_size,))
    reset_key, key = jax.random.split(key)
    env_state = envs.reset(env, reset_key, num_episodes)
    zeros = jnp.zeros((num_episodes,))

    def observe(obs):
        return obs if obs_stats is None else normalize.normalize(obs_stats, obs, obs_clip)

    def one_step(carry: _EvalCarry, t):
        key, plan_key, reset_key = jax.random.split(carry.key, 3)
        plan = jax.lax.cond(
            t % horizon == 0,
            lambda: planner(params, observe(carry.env_state.obs), log_std, plan_key),
            lambda: carry.plan,
        )
        action = jnp.clip(plan[:, t % horizon], -1.0, 1.0)
        env_state, result = envs.step(env, carry.env_state, action, reset_key, episode_length)
        alive = carry.alive & ~(result.terminated | result.truncated)
        return _EvalCarry(
            env_state, plan, alive,
            carry.returns + jnp.where(carry.alive, result.reward, 0.0),
            carry.lengths + carry.alive,
            key,
        ), None

    plan0 = jnp.zeros((num_episodes, horizon, env.action_size))
    carry = _EvalCarry(env_state, plan0, jnp.ones((num_episodes,), bool), zeros, zeros, key)
    carry, _ = jax.lax.scan(one_step, carry, jnp.arange(episode_length))
    return EpisodeResults(carry.returns, carry.lengths)
