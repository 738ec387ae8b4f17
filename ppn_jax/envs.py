"""The environments' common shape, and the vectorised, auto-resetting environment layer over it.

Every task (`tasks.py` names them) is an object with brax's `Env` interface: `reset(key) -> state`,
`step(state, action) -> state`, `action_size`, where a state has `obs` [O], `reward` [] and `done` []. The MJX
tasks brax lacks and the adapter for MuJoCo Playground live in `mjx_envs.py`; here lives `toy_balance`, a cheap
pure-JAX task for tests and smoke runs, which needs neither brax nor MuJoCo (so a toy run does not import them).

The layer keeps *termination* (the episode really ended: no bootstrap) and *truncation* (the time limit cut it:
bootstrap from the true last observation) apart, and resets each finished env with a fresh random initial state.
"""

from __future__ import annotations

import functools
from typing import Any, Protocol

import jax
import jax.numpy as jnp
from flax import struct

from ppn_jax.errors import ConfigError


class Env(Protocol):
    """brax's `Env` interface, as the trainer reads it."""

    action_size: int

    def reset(self, rng: jax.Array) -> Any: ...

    def step(self, state: Any, action: jax.Array) -> Any: ...


@struct.dataclass
class State:
    """A task's state with brax's `State` fields; the trainer reads `obs` [O], `reward` [] and `done` []."""

    pipeline_state: Any
    obs: jax.Array
    reward: jax.Array
    done: jax.Array
    metrics: dict = struct.field(default_factory=dict)
    info: dict = struct.field(default_factory=dict)


class ToyBalance:
    """Keep an unstable point near the origin: x' = x + dt (x + u), u = clip(a, -1, 1), per coordinate.

    Reward 1 - |x|^2 / dim per step; terminates when any |x_j| > 1. A random policy falls within a few dozen steps,
    a linear feedback policy survives to the time limit. Two dimensions, so shapes are exercised.
    """

    dim = 2
    dt = 0.1

    def reset(self, rng: jax.Array) -> State:
        x = jax.random.uniform(rng, (self.dim,), minval=-0.2, maxval=0.2)
        zero = jnp.zeros(())
        return State(pipeline_state=x, obs=x, reward=zero, done=zero, metrics={}, info={})

    def step(self, state: State, action: jax.Array) -> State:
        x = state.pipeline_state
        x = x + self.dt * (x + jnp.clip(action, -1.0, 1.0))
        reward = 1.0 - jnp.mean(jnp.square(x))
        done = jnp.any(jnp.abs(x) > 1.0).astype(jnp.float32)
        return state.replace(pipeline_state=x, obs=x, reward=reward, done=done)

    @property
    def observation_size(self) -> int:
        return self.dim

    @property
    def action_size(self) -> int:
        return self.dim

    @property
    def backend(self) -> str:
        return "jax"


def check_env(env) -> None:
    """ConfigError with one sentence unless `env` has brax's `Env` interface and its states the fields the trainer
    reads: a vector observation, a scalar reward and done. Traces one reset and one step, runs nothing."""
    missing = [name for name in ("reset", "step") if not callable(getattr(env, name, None))]
    if missing or not isinstance(getattr(env, "action_size", None), int):
        what = ", ".join(missing + ([] if isinstance(getattr(env, "action_size", None), int) else ["action_size"]))
        raise ConfigError(f"the environment object {type(env).__name__} lacks {what}; it needs brax's Env interface: "
                          "reset(key) -> state, step(state, action) -> state and an integer action_size.")
    try:
        first = jax.eval_shape(lambda: env.reset(jax.random.PRNGKey(0)))  # the key traced too: nothing compiles
        after = jax.eval_shape(env.step, first, jax.ShapeDtypeStruct((env.action_size,), jnp.float32))
    except Exception as e:  # the user's code: any failure is theirs to see, in one sentence
        raise ConfigError(f"the environment object {type(env).__name__} failed a traced reset and step "
                          f"({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}).") from e
    for state, when in ((first, "reset"), (after, "step")):
        fields = {name: getattr(state, name, None) for name in ("obs", "reward", "done")}
        if any(value is None for value in fields.values()):
            raise ConfigError(f"the state from {type(env).__name__}.{when} lacks obs, reward or done; the trainer "
                              "reads all three.")
        if len(fields["obs"].shape) != 1 or fields["reward"].shape != () or fields["done"].shape != ():
            raise ConfigError(f"{type(env).__name__}.{when} gives obs {fields['obs'].shape}, reward "
                              f"{fields['reward'].shape}, done {fields['done'].shape}; the trainer needs a vector "
                              "observation [O] and a scalar reward and done per env.")


def observation_size(env: Env) -> int:
    """The length of the task's observation vector, from the reset's abstract shape: brax's `observation_size`
    property runs a reset op by op, tens of seconds for an MJX task on a CPU."""
    key = jax.eval_shape(lambda: jax.random.PRNGKey(0))
    return jax.eval_shape(lambda k: env.reset(k).obs, key).shape[-1]


def _strong(tree):
    """Drop weak types, so a reset state and a stepped state have one type (else jit compiles twice)."""
    return jax.tree.map(lambda x: jax.lax.convert_element_type(x, x.dtype), tree)


@struct.dataclass
class EnvState:
    """A batch of `E` environments: the task states plus the episode bookkeeping, all with leading axis [E]."""

    inner: Any  # the task's states [E]
    steps: jax.Array  # [E] int32, steps taken in the current episode
    episode_return: jax.Array  # [E] float32, undiscounted raw reward so far in the current episode

    @property
    def obs(self) -> jax.Array:
        return self.inner.obs


@struct.dataclass
class StepResult:
    """What one vectorised step tells the learner, each [E] (next_obs [E, obs])."""

    next_obs: jax.Array  # the true observation after the action; the final one where the episode ended
    reward: jax.Array  # raw reward for the action
    terminated: jax.Array  # bool: the episode ended for real (no bootstrap)
    truncated: jax.Array  # bool: the time limit cut the episode (bootstrap from next_obs)
    finished_return: jax.Array  # raw return of the episode that ended here, 0 elsewhere
    finished_length: jax.Array  # length of the episode that ended here, 0 elsewhere


# reset and fresh_states are jitted (inlined where they are traced): called eagerly, an MJX reset runs op by op,
# which on a CPU first compiles every op on its own (about a minute for swimmer).
@functools.partial(jax.jit, static_argnums=(0, 2))
def reset(env: Env, key: jax.Array, num_envs: int) -> EnvState:
    inner = fresh_states(env, key, num_envs)
    return EnvState(
        inner=inner,
        steps=jnp.zeros((num_envs,), jnp.int32),
        episode_return=jnp.zeros((num_envs,), jnp.float32),
    )


@functools.partial(jax.jit, static_argnums=(0, 2))
def fresh_states(env: Env, key: jax.Array, num_envs: int) -> Any:
    """New random initial states [E] for the envs whose episodes end (`step`'s `fresh`)."""
    return _strong(jax.vmap(env.reset)(jax.random.split(key, num_envs)))


def step(
    env: Env, state: EnvState, action: jax.Array, fresh: Any, episode_length: int
) -> tuple[EnvState, StepResult]:
    """Step every env with `action` [E, act] (already clipped to the action bounds); an env whose episode ended
    starts its next one from its entry of `fresh` [E] (see `fresh_states`).

    A terminal step that also hits the time limit counts as a termination (nothing to bootstrap).
    """
    stepped = _strong(jax.vmap(env.step)(state.inner, action))
    steps = state.steps + 1
    terminated = stepped.done > 0
    truncated = (steps >= episode_length) & ~terminated
    ended = terminated | truncated
    episode_return = state.episode_return + stepped.reward

    def select(new, old):
        return jnp.where(ended.reshape(ended.shape + (1,) * (old.ndim - 1)), new, old)

    result = StepResult(
        next_obs=stepped.obs,
        reward=stepped.reward,
        terminated=terminated,
        truncated=truncated,
        finished_return=jnp.where(ended, episode_return, 0.0),
        finished_length=jnp.where(ended, steps, 0),
    )
    next_state = EnvState(
        inner=jax.tree.map(select, fresh, stepped),
        steps=jnp.where(ended, 0, steps),
        episode_return=jnp.where(ended, 0.0, episode_return),
    )
    return next_state, result
