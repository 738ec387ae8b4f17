"""Networks (flax): PPN's encoder, residual transition and heads; and baselines' separate actor and critic.

Both are exposed as a `Network` of pure functions of (params, ...), so the core module, the losses and the
rollout never depend on flax. Shapes: obs [..., O], abstract state s [..., Y], action a [..., A].
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp

from ppn_jax import normalize


def unit_length(z: jax.Array) -> jax.Array:
    """P(z) = z / max(|z|, 1e-6) over the last axis (TreeQN's projection of the abstract state)."""
    return z / jnp.maximum(jnp.linalg.norm(z, axis=-1, keepdims=True), 1e-6)


def _small(key, shape, dtype=jnp.float32):
    # A near-zero policy mean at the start, so every action dimension starts centred.
    return 0.01 * nn.initializers.lecun_normal()(key, shape, dtype)


class Inits(NamedTuple):
    """Kernel initialisers of a network's layers (biases start at zero)."""

    hidden: Callable
    policy: Callable
    value: Callable  # the value and reward heads


def make_inits(kind: str) -> Inits:
    """'lecun': LeCun normal, the policy head's scaled by 0.01; 'orthogonal': OpenAI baselines' ortho_init with gain
    sqrt(2) for hidden layers, 0.01 for the policy head and 1 for the value head."""
    if kind == "orthogonal":
        ortho = nn.initializers.orthogonal
        return Inits(hidden=ortho(jnp.sqrt(2.0)), policy=ortho(0.01), value=ortho(1.0))
    if kind == "lecun":
        lecun = nn.initializers.lecun_normal()
        return Inits(hidden=lecun, policy=_small, value=lecun)
    raise ValueError(f"unknown network_init {kind!r}")


class PPNModel(nn.Module):
    """Encoder (2 tanh layers, unit length), residual action-conditioned transition, policy/value/reward heads."""

    action_size: int
    hidden_size: int = 128
    project: bool = True  # TreeQN's unit-length projection of every abstract state
    dtype: jnp.dtype = jnp.float32  # the layers' computation; parameters stay float32
    init_scheme: str = "lecun"  # make_inits

    def _project(self, z):
        return unit_length(z) if self.project else z

    def setup(self):
        h, dense, inits = self.hidden_size, functools.partial(nn.Dense, dtype=self.dtype), make_inits(self.init_scheme)
        self.encoder_layers = [dense(h, kernel_init=inits.hidden), dense(h, kernel_init=inits.hidden)]
        self.transition_layers = [dense(h, kernel_init=inits.hidden), dense(h, kernel_init=inits.hidden)]
        self.policy_head = dense(self.action_size, kernel_init=inits.policy)
        self.value_head = dense(1, kernel_init=inits.value)
        self.reward_head = dense(1, kernel_init=inits.value)

    def encode(self, obs):
        z = obs
        for layer in self.encoder_layers:
            z = jnp.tanh(layer(z))
        return self._project(z)

    def transition(self, s, a):
        """s' = P(z) after two residual layers z = z + tanh(W [z, a]): the change of the state is predicted."""
        z = s
        for layer in self.transition_layers:
            z = z + jnp.tanh(layer(jnp.concatenate([z, a], axis=-1)))
        return self._project(z)

    def policy_mean(self, s):
        return self.policy_head(s)

    def value(self, s):
        return self.value_head(s)[..., 0]

    def reward(self, s, a):
        return self.reward_head(jnp.concatenate([s, a], axis=-1))[..., 0]

    def __call__(self, obs, a):
        s = self.encode(obs)
        return self.policy_mean(s), self.value(s), self.reward(s, a), self.transition(s, a)


class _MLP(nn.Module):
    sizes: tuple[int, ...]
    out_init: Callable = nn.initializers.lecun_normal()
    hidden_init: Callable = nn.initializers.lecun_normal()
    dtype: jnp.dtype = jnp.float32

    @nn.compact
    def __call__(self, x):
        for size in self.sizes[:-1]:
            x = jnp.tanh(nn.Dense(size, kernel_init=self.hidden_init, dtype=self.dtype)(x))
        return nn.Dense(self.sizes[-1], kernel_init=self.out_init, dtype=self.dtype)(x)


class BaselinesModel(nn.Module):
    """OpenAI baselines' MuJoCo network: separate 64x64 tanh actor and critic on the observation itself."""

    action_size: int
    hidden_size: int = 64
    dtype: jnp.dtype = jnp.float32
    init_scheme: str = "lecun"  # make_inits

    def setup(self):
        h, inits = self.hidden_size, make_inits(self.init_scheme)
        self.actor = _MLP((h, h, self.action_size), out_init=inits.policy, hidden_init=inits.hidden, dtype=self.dtype)
        self.critic = _MLP((h, h, 1), out_init=inits.value, hidden_init=inits.hidden, dtype=self.dtype)

    def encode(self, obs):
        return obs

    def policy_mean(self, s):
        return self.actor(s)

    def value(self, s):
        return self.critic(s)[..., 0]

    def __call__(self, obs, a):
        return self.policy_mean(obs), self.value(obs)


def observe(obs_stats, obs: jax.Array, obs_clip) -> jax.Array:
    """The network's input for raw observations [..., O]: normalised with the frozen running statistics, clipped to
    [-obs_clip, obs_clip]; obs_stats None (a run without observation normalisation) passes them through."""
    return obs if obs_stats is None else normalize.normalize(obs_stats, obs, obs_clip)


def act(net: Network, params, obs_stats, obs: jax.Array, obs_clip) -> jax.Array:
    """The policy mean [..., A] for raw observations [..., O]: normalise, encode, policy head. Every place that acts
    (the rollout, evaluation and its planners, load_policy) goes through here."""
    return net.policy_mean(params, net.encode(params, observe(obs_stats, obs, obs_clip)))


class Network(NamedTuple):
    """Pure functions over a parameter tree. `transition` and `reward` are None for a network without a model."""

    init: Callable  # (key, obs [O], action [A]) -> params
    encode: Callable  # (params, obs [..., O]) -> s [..., Y]
    policy_mean: Callable  # (params, s [..., Y]) -> mean [..., A]
    value: Callable  # (params, s [..., Y]) -> [...]
    transition: Callable | None  # (params, s [..., Y], a [..., A]) -> s' [..., Y]
    reward: Callable | None  # (params, s [..., Y], a [..., A]) -> [...]


@functools.cache  # one Network per shape, so programs built from it (evaluate.run_seeds) are compiled once
def make_network(kind: str, action_size: int, hidden_size: int = 128, project_states: bool = True,
                 dtype: str = "float32", init: str = "lecun") -> Network:
    """dtype: what the layers compute in ('bfloat16': mixed precision); every function's outputs are float32.
    init: the initial weights (`make_inits`)."""
    compute = jnp.dtype(dtype)
    if kind == "ppn":
        model = PPNModel(action_size=action_size, hidden_size=hidden_size, project=project_states, dtype=compute,
                         init_scheme=init)
    elif kind == "baselines":
        model = BaselinesModel(action_size=action_size, dtype=compute, init_scheme=init)
    else:
        raise ValueError(f"unknown network {kind!r}")
    return network_from_module(model, has_model=kind == "ppn", outputs_float32=compute != jnp.float32)


def network_from_module(model: nn.Module, has_model: bool = True, outputs_float32: bool = False) -> Network:
    """A `Network` of a flax module's methods: `encode`, `policy_mean`, `value` and, where `has_model`,
    `transition` and `reward` (shapes as `Network` gives them), and a `__call__(obs, action)` that touches every
    layer, for `init`. The way to train a network of your own: subclass `PPNModel` (or write a module with these
    methods) and pass `make_train(config, network=network_from_module(MyModel(action_size=...)))`.
    outputs_float32: cast every output to float32 (for layers computing in a lower precision)."""

    def method(name):
        fn = getattr(type(model), name)
        if not outputs_float32:
            return lambda params, *args: model.apply(params, *args, method=fn)
        # Losses, log-probabilities and the carried abstract state stay float32 around bfloat16 layers.
        return lambda params, *args: model.apply(params, *args, method=fn).astype(jnp.float32)

    return Network(
        init=lambda key, obs, action: model.init(key, obs, action),
        encode=method("encode"),
        policy_mean=method("policy_mean"),
        value=method("value"),
        transition=method("transition") if has_model else None,
        reward=method("reward") if has_model else None,
    )
