"""Collecting one segment of experience with the behaviour policy (a lax.scan over unroll_length steps)."""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from ppn_jax import distribution, envs, normalize
from ppn_jax.envs import Env
from ppn_jax.networks import Network, act


class Trajectory(NamedTuple):
    """One segment, time-major [T, E, ...]."""

    obs: jax.Array  # [T, E, O] raw x_t
    action: jax.Array  # [T, E, A] sampled, unclipped
    logp: jax.Array  # [T, E] log pi_old(a_t | s^0_t)
    step: envs.StepResult  # fields [T, E] (next_obs [T, E, O])
    discounted_return: jax.Array  # [T, E] running discounted raw return (for reward normalisation statistics)


class RolloutCarry(NamedTuple):
    env_state: envs.EnvState
    discounted_return: jax.Array  # [E]
    key: jax.Array


class StepInputs(NamedTuple):
    """What the rollout's loop reads at each step."""

    act_key: jax.Array  # the policy's sampling key
    fresh: Any  # the step's fresh states [E] (None: the segment's, per_segment)


class StepKeys(NamedTuple):
    act: jax.Array  # [T] the policy's sampling key of each step
    reset: jax.Array  # [T] the fresh states' key of each step


def policy_action(net: Network, params, obs_stats, obs, log_std, key, obs_clip):
    """Sample unclipped actions [E, A] for raw obs [E, O] (obs_stats None: not normalised); returns (action,
    log-prob [E])."""
    mean = act(net, params["net"], obs_stats, obs, obs_clip)
    action = distribution.sample(key, mean, log_std)
    return action, distribution.log_prob(action, mean, log_std)


def collect(
    env: Env,
    net: Network,
    params,
    obs_stats: normalize.RunningStats | None,
    log_std: jax.Array,
    carry: RolloutCarry,
    *,
    unroll_length: int,
    episode_length: int,
    gamma: jax.Array,
    obs_clip: jax.Array,
    reset_states: str,
) -> tuple[RolloutCarry, Trajectory]:
    """Run the behaviour policy for unroll_length steps in every env; actions are clipped to [-1, 1] for the env.

    obs_stats: the frozen observation statistics, or None where observations are not normalised.
    reset_states: 'every_step' gives the envs that end at step t fresh states drawn for step t, 'per_segment' one
    set drawn here for the whole segment.
    """
    num_envs = carry.discounted_return.shape[0]
    segment_fresh = None
    if reset_states == "per_segment":
        segment_key, key = jax.random.split(carry.key)
        carry = carry._replace(key=key)
        segment_fresh = envs.fresh_states(env, segment_key, num_envs)
    next_key, keys = step_keys(carry.key, unroll_length)
    # Every step's fresh states as one batched reset [T, E] before the loop instead of one reset per step inside
    # it: the same states from the same keys, in a fraction of the kernels, for T x E states of memory.
    step_fresh = None if segment_fresh is not None else jax.vmap(
        lambda key: envs.fresh_states(env, key, num_envs))(keys.reset)

    def one_step(carry: RolloutCarry, step: StepInputs):
        obs = carry.env_state.obs
        action, logp = policy_action(net, params, obs_stats, obs, log_std, step.act_key, obs_clip)
        fresh = segment_fresh if step.fresh is None else step.fresh
        env_state, result = envs.step(env, carry.env_state, jnp.clip(action, -1.0, 1.0), fresh, episode_length)
        discounted = carry.discounted_return * gamma + result.reward
        ended = result.terminated | result.truncated
        next_carry = RolloutCarry(env_state, jnp.where(ended, 0.0, discounted), carry.key)
        return next_carry, Trajectory(obs, action, logp, result, discounted)

    carry, trajectory = jax.lax.scan(one_step, carry, StepInputs(keys.act, step_fresh), length=unroll_length)
    return carry._replace(key=next_key), trajectory


def step_keys(key: jax.Array, unroll_length: int) -> tuple[jax.Array, StepKeys]:
    """A segment's per-step keys, split from `key` one step after another; returns (the key after the segment,
    the keys)."""

    def split(key, _):
        key, act_key, reset_key = jax.random.split(key, 3)
        return key, StepKeys(act_key, reset_key)

    return jax.lax.scan(split, key, None, length=unroll_length)
