"""Running mean and variance (OpenAI baselines' RunningMeanStd), for observations and returns. Arrays only."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

_EPS = 1e-8


@struct.dataclass
class RunningStats:
    """Mean and variance over every row seen so far, per feature (shape [F], or [] for a scalar stream)."""

    mean: jax.Array
    var: jax.Array
    count: jax.Array  # float32 scalar; starts at 1e-4 as in baselines, so the first update nearly replaces the prior


def init_stats(shape: tuple[int, ...] = ()) -> RunningStats:
    return RunningStats(
        mean=jnp.zeros(shape, jnp.float32), var=jnp.ones(shape, jnp.float32), count=jnp.asarray(1e-4, jnp.float32)
    )


def update_stats(stats: RunningStats, batch: jax.Array) -> RunningStats:
    """Merge a batch [..., *F] (all leading axes are samples) into the statistics (Chan et al.'s parallel rule)."""
    batch = batch.reshape((-1,) + stats.mean.shape)
    batch_count = jnp.asarray(batch.shape[0], jnp.float32)
    batch_mean = jnp.mean(batch, axis=0)
    batch_var = jnp.var(batch, axis=0)
    delta = batch_mean - stats.mean
    total = stats.count + batch_count
    mean = stats.mean + delta * batch_count / total
    m2 = stats.var * stats.count + batch_var * batch_count + jnp.square(delta) * stats.count * batch_count / total
    return RunningStats(mean=mean, var=m2 / total, count=total)


def normalize(stats: RunningStats, x: jax.Array, clip: jax.Array) -> jax.Array:
    """(x - mean) / std, clipped to [-clip, clip]."""
    return jnp.clip((x - stats.mean) / jnp.sqrt(stats.var + _EPS), -clip, clip)


def scale(stats: RunningStats, x: jax.Array, clip: jax.Array) -> jax.Array:
    """x / std without centring (reward scaling by the return's std), clipped to [-clip, clip]."""
    return jnp.clip(x / jnp.sqrt(stats.var + _EPS), -clip, clip)
