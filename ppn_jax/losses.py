"""PPN's depth-based clipped losses; PPO2's loss is the special case alpha_r = 0, d_pi = 1, d_v = 0.

All per-sample inputs are windows [B, S] over depth i = 0..S-1 (sample t's entries for step t + i), see
`targets`. One formula serves every clipping scheme: each head is clipped around a *reference*, and the scheme
only decides which reference is passed in:

| scheme     | ratio reference logp_ref            | value reference       | reward reference        |
| grounded   | log pi_old(a_{t+i} | s^0_{t+i})     | v_old(s^0_{t+i})      | rhat_old(s^0_{t+i}, .)  |
| ungrounded | log pi_old(a_{t+i} | s^i_{t,old})   | v_old(s^i_{t,old})    | rhat_old(s^i_{t,old}, .)|
| none       | as grounded                         | (heads unclipped)     | (heads unclipped)       |

The clipped ratio is clip(pi/pi_ref, 1-eps, 1+eps) * pi_ref/pi_old; with the grounded reference that is
clip(pi/pi_old, 1-eps, 1+eps), PPO's clip.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ppn_jax import core, distribution
from ppn_jax.networks import Network


class LossInputs(NamedTuple):
    """One minibatch of B samples, windows over S depths."""

    obs: jax.Array  # [B, O]   normalised x_t
    actions: jax.Array  # [B, S, A] a_{t+i}, unclipped
    advantages: jax.Array  # [B, S]  A_{t+i}
    returns: jax.Array  # [B, S]  R_{t+i}
    rewards: jax.Array  # [B, S]  r_{t+i} (scaled)
    logp_old: jax.Array  # [B, S]  log pi_old(a_{t+i} | s^0_{t+i, old})
    mask: jax.Array  # [B, S]  m^i_t
    ref_logp: jax.Array  # [B, S]  reference of the ratio clip
    ref_value: jax.Array  # [B, S]  reference of the value clip
    ref_reward: jax.Array  # [B, S]  reference of the reward clip


class LossSettings(NamedTuple):
    """Compile-time choices of the loss."""

    num_states: int  # S: depths the windows and the rollout cover
    use_reward: bool  # evaluate the reward head (False when no agent of the program has d_r > 0)
    regression: str  # 'huber', 'squared', or 'either' (both computed, LossParams.huber selects per agent)
    unroll_depth: bool = True  # unroll the depth rollout's scan (config.unroll_depth, same default)


class LossParams(NamedTuple):
    """Traced scalars: coefficients, clip ranges, and the depths, so that agents of one program may differ in them."""

    clip_eps: jax.Array
    value_clip_eps: jax.Array
    reward_clip_eps: jax.Array
    alpha_v: jax.Array
    alpha_r: jax.Array
    alpha_h: jax.Array
    d_pi: jax.Array  # int: policy terms at depths i < d_pi
    d_v: jax.Array  # int: value terms at depths i <= d_v
    d_r: jax.Array  # int: reward terms at depths i < d_r
    clip_heads: jax.Array  # bool: False for the 'none' scheme (value and reward heads unclipped)
    # bool: the depth-0 term at full weight plus the mean of the deeper ones (a Python False skips the choice)
    real_state_full: jax.Array | bool = False
    # bool: depth >= 1 terms train the encoder (a Python True skips the choice)
    encoder_model_gradients: jax.Array | bool = True
    # bool: the policy's log-std is params["log_std"], else the schedule's (a Python True skips the choice)
    learned_std: jax.Array | bool = True
    huber: jax.Array | bool = True  # bool: Huber, else squared, where LossSettings.regression is 'either'

    @classmethod
    def from_hyperparams(cls, hp) -> LossParams:
        return cls(**{name: getattr(hp, name) for name in cls._fields})


class LossMetrics(NamedTuple):
    """Per-depth arrays are [S] (masked means over the batch; zero beyond a head's depth)."""

    total: jax.Array
    policy: jax.Array  # [S]
    value: jax.Array  # [S]
    reward: jax.Array  # [S]
    policy_clip_frac: jax.Array  # [S] fraction of terms where the clipped branch was selected
    value_clip_frac: jax.Array  # [S]
    reward_clip_frac: jax.Array  # [S]
    reward_error: jax.Array  # [S] mean squared reward-prediction error
    masked_frac: jax.Array  # [S] fraction of samples whose depth-i terms are masked by an episode or segment end
    entropy: jax.Array
    approx_kl: jax.Array  # E[(r - 1) - log r] at depth 0


def regression_loss(error: jax.Array, kind: str, huber: jax.Array | bool = True) -> jax.Array:
    """h(error): Huber with delta 1 (0.5 e^2 for |e| <= 1, |e| - 0.5 beyond) or 0.5 e^2; kind 'either': Huber where
    the traced bool `huber` holds."""
    squared = 0.5 * jnp.square(error)
    if kind == "squared":
        return squared
    abs_error = jnp.abs(error)
    quadratic = jnp.minimum(abs_error, 1.0)
    huber_loss = 0.5 * jnp.square(quadratic) + (abs_error - quadratic)
    return jnp.where(huber, huber_loss, squared) if kind == "either" else huber_loss


# Cap of log(pi_ref / pi_old): e^60 ~ 1e26 times any advantage and its derivatives stays finite in float32.
MAX_LOG_REF_RATIO = 60.0


def clipped_surrogate(logp, logp_old, logp_ref, advantages, eps):
    """max(-ratio A, -ratio_clip A) and whether the clipped branch was selected; elementwise.

    ratio = pi / pi_old; ratio_clip = clip(pi / pi_ref, 1-eps, 1+eps) * pi_ref / pi_old. Neither factor is formed
    where it can overflow: the ratio comes from its own log, and pi / pi_ref enters its exponential capped just above
    the clip range (an ungrounded reference far from the taken action makes that log large; the cap does not move
    the clipped value, and its gradient there is zero either way). pi_ref / pi_old has its log capped at
    MAX_LOG_REF_RATIO: for an action sampled from pi_old that log stays near |z|^2 / 2 for the sample's
    standard-normal noise z, far below the cap, and beyond it the unselected branch's infinite derivative would
    turn every gradient into NaN. With the grounded reference (pi_ref = pi_old) this is PPO's clipped surrogate,
    bit for bit.
    """
    log_ref_ratio = logp - logp_ref
    ratio = jnp.exp(logp - logp_old)
    capped_ref_ratio = jnp.exp(jnp.minimum(log_ref_ratio, jnp.log1p(eps) + 1.0))
    ratio_clip = jnp.clip(capped_ref_ratio, 1.0 - eps, 1.0 + eps) * jnp.exp(
        jnp.minimum(logp_ref - logp_old, MAX_LOG_REF_RATIO))
    unclipped, clipped = -ratio * advantages, -ratio_clip * advantages
    # Inside the clip range both branches are equal up to rounding: only outside can the clipped one be selected.
    selected = (jnp.abs(capped_ref_ratio - 1.0) > eps) & (clipped > unclipped)
    return jnp.maximum(unclipped, clipped), selected


def clipped_regression(prediction, reference, target, eps, kind: str, clip, huber: jax.Array | bool = True):
    """max(h(pred - target), h(pred_clip - target)), pred_clip = ref + clip(pred - ref, -eps, eps), where `clip`
    (a traced bool) holds, else h(pred - target); elementwise. kind and huber: `regression_loss`'s."""
    unclipped = regression_loss(prediction - target, kind, huber)
    clipped = regression_loss(reference + jnp.clip(prediction - reference, -eps, eps) - target, kind, huber)
    selected = clip & (jnp.abs(prediction - reference) > eps) & (clipped > unclipped)
    return jnp.where(selected, clipped, unclipped), selected


def _per_sample_mean(values, weights):
    """Sum over depth divided by the number of valid terms: [B, S] -> [B]."""
    return jnp.sum(values * weights, axis=1) / jnp.maximum(jnp.sum(weights, axis=1), 1.0)


def head_loss(values, weights, real_state_full):
    """One head's per-sample loss over depth, [B, S] -> [B]: the mean of its valid terms, or (real_state_full, a
    traced bool) the depth-0 term plus the mean of the valid deeper ones. Equal when a head has one term."""
    if real_state_full is False:
        return _per_sample_mean(values, weights)
    deeper = _per_sample_mean(values[:, 1:], weights[:, 1:])
    return jnp.where(real_state_full, values[:, 0] * weights[:, 0] + deeper, _per_sample_mean(values, weights))


def _per_depth_mean(values, weights):
    """Masked mean over the batch at each depth: [B, S] -> [S]."""
    return jnp.sum(values * weights, axis=0) / jnp.maximum(jnp.sum(weights, axis=0), 1.0)


def depth_weights(mask: jax.Array, depth) -> jax.Array:
    """mask [B, S] restricted to depths i < depth."""
    return mask * (jnp.arange(mask.shape[1]) < depth)


def ungrounded_references(
    net: Network, old_params, obs: jax.Array, actions: jax.Array, log_std: jax.Array, num_states: int,
    with_reward: bool,
) -> tuple[jax.Array, jax.Array, jax.Array | None]:
    """(log pi_old(a_{t+i} | s^i_old), v_old(s^i_old), rhat_old(s^i_old, a_{t+i})), each [B, S], from one depth
    rollout with the old parameters; computed once per iteration, before the epochs."""
    old = core.predict(net, old_params, obs, actions, num_states, with_reward)
    logp = distribution.log_prob(actions, old.mean, jnp.broadcast_to(log_std, old.mean.shape[-1:]))
    return logp, old.value, old.reward


def ppn_loss(
    params,
    batch: LossInputs,
    scheduled_log_std: jax.Array,
    net: Network,
    settings: LossSettings,
    loss_params: LossParams,
) -> tuple[jax.Array, LossMetrics]:
    """L = mean_t (L^pi_t + alpha_v L^v_t + alpha_r L^r_t); PPO2's loss when alpha_r = 0, d_pi = 1, d_v = 0.

    params: {"net": network parameters, optionally "log_std": [A] learned}; scheduled_log_std: [] or [A], used
    when params has no "log_std" or loss_params.learned_std is false.
    """
    B, S = batch.mask.shape
    assert batch.actions.shape[:2] == (B, S) and settings.num_states == S, (batch.actions.shape, settings)
    pred = core.predict(
        net, params["net"], batch.obs, batch.actions, settings.num_states, settings.use_reward, settings.unroll_depth,
        loss_params.encoder_model_gradients,
    )
    log_std = params.get("log_std", scheduled_log_std)
    if loss_params.learned_std is not True:
        log_std = jnp.where(loss_params.learned_std, log_std, scheduled_log_std)
    log_std = jnp.broadcast_to(log_std, pred.mean.shape[-1:])

    logp = distribution.log_prob(batch.actions, pred.mean, log_std)  # [B, S]
    policy_terms, policy_clipped = clipped_surrogate(
        logp, batch.logp_old, batch.ref_logp, batch.advantages, loss_params.clip_eps
    )
    w_pi = depth_weights(batch.mask, loss_params.d_pi)
    entropy = distribution.entropy(log_std)
    policy_loss = head_loss(policy_terms, w_pi, loss_params.real_state_full) - loss_params.alpha_h * entropy

    value_terms, value_clipped = clipped_regression(
        pred.value, batch.ref_value, batch.returns, loss_params.value_clip_eps, settings.regression,
        loss_params.clip_heads, loss_params.huber,
    )
    w_v = depth_weights(batch.mask, loss_params.d_v + 1)
    value_loss = head_loss(value_terms, w_v, loss_params.real_state_full)

    total = policy_loss + loss_params.alpha_v * value_loss
    zeros = jnp.zeros(settings.num_states)
    reward_metrics = dict(reward=zeros, reward_clip_frac=zeros, reward_error=zeros)
    if settings.use_reward:
        reward_terms, reward_clipped = clipped_regression(
            pred.reward, batch.ref_reward, batch.rewards, loss_params.reward_clip_eps, settings.regression,
            loss_params.clip_heads, loss_params.huber,
        )
        w_r = depth_weights(batch.mask, loss_params.d_r)
        total = total + loss_params.alpha_r * head_loss(reward_terms, w_r, loss_params.real_state_full)
        reward_metrics = dict(
            reward=_per_depth_mean(reward_terms, w_r),
            reward_clip_frac=_per_depth_mean(reward_clipped, w_r),
            reward_error=_per_depth_mean(jnp.square(pred.reward - batch.rewards), w_r),
        )

    log_ratio0 = logp[:, 0] - batch.logp_old[:, 0]
    metrics = LossMetrics(
        total=jnp.mean(total),
        policy=_per_depth_mean(policy_terms, w_pi),
        value=_per_depth_mean(value_terms, w_v),
        policy_clip_frac=_per_depth_mean(policy_clipped, w_pi),
        value_clip_frac=_per_depth_mean(value_clipped, w_v),
        masked_frac=1.0 - jnp.mean(batch.mask, axis=0),
        entropy=entropy,
        approx_kl=jnp.mean(jnp.expm1(log_ratio0) - log_ratio0),
        **reward_metrics,
    )
    return jnp.mean(total), metrics
