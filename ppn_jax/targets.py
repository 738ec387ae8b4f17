"""Advantages, and the per-sample windows of future data with their validity masks. Arrays only.

Layout: segment arrays are time-major [T, E, ...]; windows are sample-major [N = T * E, S, ...], sample (t, e) at
row t * E + e, depth i on the second axis.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def gae(
    rewards: jax.Array,
    values: jax.Array,
    next_values: jax.Array,
    terminated: jax.Array,
    truncated: jax.Array,
    gamma: jax.Array,
    lam: jax.Array,
) -> jax.Array:
    """GAE(gamma, lambda) over a segment, all arguments [T, E] (flags bool), returns advantages [T, E].

    `next_values[t]` is the value of the true observation after step t (the final one where the episode ended), so
    a truncated step bootstraps from it; a terminated step does not bootstrap; neither passes advantage back
    across the episode boundary. The last step of the segment bootstraps from `next_values[-1]`.
    """
    assert rewards.shape == values.shape == next_values.shape == terminated.shape == truncated.shape
    not_terminated = 1.0 - terminated.astype(jnp.float32)
    continues = not_terminated * (1.0 - truncated.astype(jnp.float32))
    deltas = rewards + gamma * not_terminated * next_values - values

    def backward(advantage_after, step):
        delta, cont = step
        advantage = delta + gamma * lam * cont * advantage_after
        return advantage, advantage

    _, advantages = jax.lax.scan(backward, jnp.zeros_like(values[0]), (deltas, continues), reverse=True)
    return advantages


def window_indices(length: int, num_states: int) -> jax.Array:
    """[T, S] indices t + i into the segment, clipped to its last step (clipped entries are masked)."""
    t = jnp.arange(length)[:, None] + jnp.arange(num_states)[None, :]
    return jnp.minimum(t, length - 1)


def validity_mask(ended: jax.Array, num_states: int) -> jax.Array:
    """m^i_t for ended [T, E] (terminated or truncated after step t): [T, S, E] float32.

    m^i_t = 1 iff t + i < T and no episode end at steps t .. t+i-1, so x_{t+i} is in x_t's episode; m^0_t = 1.
    """
    length = ended.shape[0]
    t = jnp.arange(length)[:, None]
    i = jnp.arange(num_states)[None, :]
    inside = (t + i < length)[:, :, None]  # [T, S, 1]
    ended_before = ended[jnp.clip(t + i - 1, 0, length - 1)] & (i >= 1)[:, :, None]  # end at step t+i-1, i >= 1
    keep = inside & ~ended_before
    return jnp.cumprod(keep.astype(jnp.float32), axis=1)


def windows(x: jax.Array, num_states: int) -> jax.Array:
    """x_{t+i} for every sample: [T, E, ...] -> [T * E, S, ...] (entries past the segment repeat its last step)."""
    length, num_envs = x.shape[:2]
    gathered = x[window_indices(length, num_states)]  # [T, S, E, ...]
    gathered = jnp.swapaxes(gathered, 1, 2)  # [T, E, S, ...]
    return gathered.reshape((length * num_envs, num_states) + x.shape[2:])


def samples(x: jax.Array) -> jax.Array:
    """[T, E, ...] -> [T * E, ...] in the same sample order as `windows`."""
    return x.reshape((x.shape[0] * x.shape[1],) + x.shape[2:])


def mask_windows(ended: jax.Array, num_states: int) -> jax.Array:
    """The validity mask in sample-major layout: [T, E] -> [T * E, S]."""
    mask = jnp.swapaxes(validity_mask(ended, num_states), 1, 2)  # [T, E, S]
    return samples(mask)
