"""The core module and the depth rollout, along the actions actually taken.

From the encoded real state s^0_t = f_enc(x_t) the rollout applies the transition along a_t, a_{t+1}, ... as one
`lax.scan` over depth, then evaluates the heads on all states at once:
    s^{i+1}_t = f_tr(s^i_t, a_{t+i}),   mean^i = f_mu(s^i_t),   v^i = f_v(s^i_t),   rhat^i = f_r(s^i_t, a_{t+i}).
`core_step` is the paper's f_core(s, a) -> (pi(s), rhat, s', v(s')) for one step, used when planning to act.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ppn_jax.networks import Network


class Predictions(NamedTuple):
    """Head outputs along the depth rollout of B samples over S states (depth i = 0..S-1)."""

    states: jax.Array  # [B, S, Y]
    mean: jax.Array  # [B, S, A]  policy mean at s^i
    value: jax.Array  # [B, S]     v(s^i)
    reward: jax.Array | None  # [B, S]  rhat(s^i, a_{t+i}); None when the reward head is unused


class CoreOutput(NamedTuple):
    mean: jax.Array  # [..., A] policy mean at s
    reward: jax.Array  # [...]    predicted reward of (s, a)
    next_state: jax.Array  # [..., Y]
    next_value: jax.Array  # [...]    v(s')


def core_step(net: Network, params, state: jax.Array, action: jax.Array) -> CoreOutput:
    """f_core(s, a) = (pi(s), rhat(s, a), s', v(s'))."""
    next_state = net.transition(params, state, action)
    return CoreOutput(
        mean=net.policy_mean(params, state),
        reward=net.reward(params, state, action),
        next_state=next_state,
        next_value=net.value(params, next_state),
    )


def rollout_states(
    net: Network, params, s0: jax.Array, actions: jax.Array, num_states: int, unroll: bool = False
) -> jax.Array:
    """s^0..s^{S-1} from s0 [B, Y] along actions [B, >= S-1, A]; returns [B, S, Y]. One lax.scan over depth,
    unrolled into straight-line code when `unroll` (no loop on the device; compile time grows with S)."""
    assert actions.shape[0] == s0.shape[0] and actions.shape[1] >= num_states - 1, (s0.shape, actions.shape)
    if num_states == 1:
        return s0[:, None]

    def transition(state, action):
        next_state = net.transition(params, state, action)
        return next_state, next_state

    depth_major_actions = jnp.swapaxes(actions[:, : num_states - 1], 0, 1)
    _, later = jax.lax.scan(transition, s0, depth_major_actions, unroll=unroll)  # [S-1, B, Y]
    return jnp.concatenate([s0[:, None], jnp.swapaxes(later, 0, 1)], axis=1)


def predict(
    net: Network, params, obs: jax.Array, actions: jax.Array, num_states: int, with_reward: bool,
    unroll: bool = False, encoder_model_gradients: bool | jax.Array = True,
) -> Predictions:
    """Encode obs [B, O], roll out along actions [B, S, A], and evaluate the heads on every state.

    encoder_model_gradients (a bool, or a traced one): when false, the states s^1.. are rolled out from
    stop_gradient(s^0), so terms at depths >= 1 train the transition and the heads but not the encoder.
    """
    s0 = net.encode(params, obs)
    if encoder_model_gradients is True:
        states = rollout_states(net, params, s0, actions, num_states, unroll)
    else:
        model_s0 = jnp.where(encoder_model_gradients, s0, jax.lax.stop_gradient(s0))
        later = rollout_states(net, params, model_s0, actions, num_states, unroll)[:, 1:]
        states = jnp.concatenate([s0[:, None], later], axis=1)
    return Predictions(
        states=states,
        mean=net.policy_mean(params, states),
        value=net.value(params, states),
        reward=net.reward(params, states, actions[:, :num_states]) if with_reward else None,
    )
