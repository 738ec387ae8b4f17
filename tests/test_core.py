"""The depth rollout (one lax.scan) against a Python loop over f_core; the abstract state stays unit length."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ppn_jax import core
from ppn_jax.networks import make_network


def test_scan_rollout_equals_a_python_loop_over_f_core():
    net = make_network("ppn", 2, hidden_size=32)
    k1, k2, k3 = jax.random.split(jax.random.PRNGKey(0), 3)
    params = net.init(k1, jnp.zeros(4), jnp.zeros(2))
    obs = jax.random.normal(k2, (5, 4))
    S = 4
    actions = jax.random.normal(k3, (5, S, 2))
    pred = jax.jit(lambda p, o, a: core.predict(net, p, o, a, S, with_reward=True))(params, obs, actions)

    s = net.encode(params, obs)
    np.testing.assert_allclose(pred.value[:, 0], net.value(params, s), rtol=1e-6)
    for i in range(S - 1):
        out = core.core_step(net, params, s, actions[:, i])
        np.testing.assert_allclose(pred.mean[:, i], out.mean, rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(pred.reward[:, i], out.reward, rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(pred.states[:, i + 1], out.next_state, rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(pred.value[:, i + 1], out.next_value, rtol=1e-5, atol=1e-7)
        s = out.next_state


def test_abstract_state_is_unit_length_after_every_transition():
    net = make_network("ppn", 3, hidden_size=16)
    k1, k2, k3 = jax.random.split(jax.random.PRNGKey(1), 3)
    params = net.init(k1, jnp.zeros(6), jnp.zeros(3))
    states = core.rollout_states(net, params, net.encode(params, 10 * jax.random.normal(k2, (7, 6))),
                                 5 * jax.random.normal(k3, (7, 10, 3)), 11)
    assert states.shape == (7, 11, 16)
    np.testing.assert_allclose(np.linalg.norm(np.asarray(states), axis=-1), 1.0, rtol=1e-5)


def test_unrolled_depth_rollout_equals_the_scan():
    net = make_network("ppn", 3, hidden_size=16)
    k1, k2, k3 = jax.random.split(jax.random.PRNGKey(2), 3)
    params = net.init(k1, jnp.zeros(6), jnp.zeros(3))
    s0, actions = net.encode(params, jax.random.normal(k2, (7, 6))), jax.random.normal(k3, (7, 4, 3))
    scanned = core.rollout_states(net, params, s0, actions, 4)
    unrolled = core.rollout_states(net, params, s0, actions, 4, unroll=True)
    np.testing.assert_allclose(unrolled, scanned, rtol=1e-6, atol=1e-7)


def test_projection_can_be_turned_off():
    obs, action = jnp.ones((4, 5)), jnp.ones((4, 3))
    norms = {}
    for project in (True, False):
        net = make_network("ppn", 3, hidden_size=16, project_states=project)
        params = net.init(jax.random.PRNGKey(0), jnp.zeros(5), jnp.zeros(3))
        s = net.encode(params, obs)
        norms[project] = (jnp.linalg.norm(s, axis=-1), jnp.linalg.norm(net.transition(params, s, action), axis=-1))
    np.testing.assert_allclose(np.asarray(norms[True]), 1.0, rtol=1e-6)
    assert float(jnp.max(jnp.abs(norms[False][0] - 1.0))) > 0.1 and float(jnp.max(jnp.abs(norms[False][1] - 1.0))) > 0.1


@pytest.mark.parametrize("kind", ["ppn", "baselines"])
def test_bfloat16_layers_keep_float32_parameters_and_outputs_near_float32(kind):
    full, mixed = (make_network(kind, 3, hidden_size=128, dtype=d) for d in ("float32", "bfloat16"))
    k1, k2, k3 = jax.random.split(jax.random.PRNGKey(3), 3)
    params = jax.jit(full.init)(k1, jnp.zeros(6), jnp.zeros(3))
    mixed_params = jax.jit(mixed.init)(k1, jnp.zeros(6), jnp.zeros(3))
    assert jax.tree.structure(params) == jax.tree.structure(mixed_params)
    assert all(x.dtype == jnp.float32 for x in jax.tree.leaves(mixed_params))
    obs, action = jax.random.normal(k2, (64, 6)), jax.random.normal(k3, (64, 3))

    def heads(net):
        s = net.encode(params, obs)
        more = [net.transition(params, s, action), net.reward(params, s, action)] if kind == "ppn" else []
        return [s, net.policy_mean(params, s), net.value(params, s), *more]

    outputs = [jax.jit(heads, static_argnums=0)(net) for net in (full, mixed)]
    for a, b in zip(*outputs, strict=True):
        assert b.dtype == jnp.float32
        # bfloat16 keeps 8 significant bits: each layer rounds to about 0.4%, compounded over three layers
        np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=0.05, atol=0.02 * float(jnp.abs(a).max()))
