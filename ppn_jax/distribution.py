"""The policy's diagonal Gaussian and its standard deviation: the schedule f_Sigma(T) or a learned log-std."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

_LOG_2PI = math.log(2.0 * math.pi)


def log_prob(action: jax.Array, mean: jax.Array, log_std: jax.Array) -> jax.Array:
    """log N(action; mean, diag(exp(log_std))^2), summed over the last axis: [..., A] -> [...]."""
    z = (action - mean) * jnp.exp(-log_std)
    return -0.5 * jnp.sum(jnp.square(z) + 2.0 * log_std + _LOG_2PI, axis=-1)


def entropy(log_std: jax.Array) -> jax.Array:
    """Entropy of the diagonal Gaussian, [A] -> []."""
    return jnp.sum(log_std + 0.5 * (_LOG_2PI + 1.0))


def sample(key: jax.Array, mean: jax.Array, log_std: jax.Array) -> jax.Array:
    """An unclipped sample, [..., A]."""
    return mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)


def scheduled_log_std(env_steps: jax.Array, total_steps: jax.Array | int, sigma_start: jax.Array, sigma_end: jax.Array,
                      xp=jnp):
    """f_Sigma(T): log-std linear in the env samples seen, from log(sigma_start) to log(sigma_end) at total_steps.

    An exponential decay of the std itself; it does not depend on the parameters. Elementwise: a scalar per agent.
    xp: the array module; numpy computes it on the host (in float32), where jax.numpy would compile a program.
    """
    progress = xp.clip(xp.asarray(env_steps, xp.float32) / total_steps, 0.0, 1.0)
    return (1.0 - progress) * xp.log(sigma_start) + progress * xp.log(sigma_end)
