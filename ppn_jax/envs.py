"""The environments' common shape, and the vectorised, auto-resetting environment layer over it.

Every task (`tasks.py` names them) is an object with brax's `Env` interface: `reset(key) -> state`,
`step(state, action) -> state`, `action_size`, where a state has `obs` [O], `reward` [] and `done` []. Here live
the tasks brax lacks on MJX and the adapter for MuJoCo Playground's environments: swimmer, which brax offers only on
its `generalized` backend (broken on current jax), is brax's own swimmer model stepped on MJX with brax's
observation and reward; `toy_balance` is a cheap pure-JAX task for tests and smoke runs.

The layer keeps *termination* (the episode really ended: no bootstrap) and *truncation* (the time limit cut it:
bootstrap from the true last observation) apart, and resets each finished env with a fresh random initial state.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from flax import struct

from ppn_jax import quiet
from ppn_jax.errors import ConfigError

quiet.install()
with quiet.mjx_import():
    from brax.envs.base import Env, PipelineEnv, State


class ToyBalance(Env):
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


class Swimmer(PipelineEnv):
    """Brax's swimmer (its `envs/assets/swimmer.xml`: viscosity 0.1, density 4000) stepped on MJX.

    Observation: joint angles without the two slider coordinates, and all joint velocities (8 values).
    Reward: forward velocity of the front tip along x minus 1e-4 |a|^2, as brax's and Gym's swimmer. No termination.
    """

    def __init__(self, forward_reward_weight=1.0, ctrl_cost_weight=1e-4, reset_noise_scale=0.1):
        from brax.io import mjcf
        from etils import epath

        sys = mjcf.load(epath.resource_path("brax") / "envs/assets/swimmer.xml")
        super().__init__(sys=sys, backend="mjx", n_frames=4)
        self._forward_reward_weight = forward_reward_weight
        self._ctrl_cost_weight = ctrl_cost_weight
        self._reset_noise_scale = reset_noise_scale

    def reset(self, rng: jax.Array) -> State:
        rng_q, rng_qd = jax.random.split(rng)
        scale = self._reset_noise_scale
        qpos = self.sys.init_q + jax.random.uniform(rng_q, (self.sys.q_size(),), minval=-scale, maxval=scale)
        qvel = jax.random.uniform(rng_qd, (self.sys.qd_size(),), minval=-scale, maxval=scale)
        pipeline_state = self.pipeline_init(qpos, qvel)
        zero = jnp.zeros(())
        return State(pipeline_state, self._get_obs(pipeline_state), zero, zero, {"x_velocity": zero}, {})

    def step(self, state: State, action: jax.Array) -> State:
        before = state.pipeline_state
        after = self.pipeline_step(before, action)
        x_velocity = (after.q[0] - before.q[0]) / self.dt
        reward = self._forward_reward_weight * x_velocity - self._ctrl_cost_weight * jnp.sum(jnp.square(action))
        metrics = {**state.metrics, "x_velocity": x_velocity}
        return state.replace(pipeline_state=after, obs=self._get_obs(after), reward=reward, metrics=metrics)

    def _get_obs(self, pipeline_state) -> jax.Array:
        return jnp.concatenate([pipeline_state.q[2:], pipeline_state.qd])


class PlaygroundEnv(Env):
    """A MuJoCo Playground environment (`mujoco_playground.MjxEnv`) behind brax's `Env` interface.

    The Playground state rides whole in `pipeline_state`, so its `info` (its own key, counters) and `metrics` go on
    as Playground keeps them. A dictionary observation (Playground's locomotion tasks: the policy's 'state' beside
    the critic's 'privileged_state') gives the policy its 'state' entry.
    """

    def __init__(self, env):
        self.playground = env

    def _wrap(self, inner) -> State:
        obs = inner.obs["state"] if isinstance(inner.obs, dict) else inner.obs
        return State(pipeline_state=inner, obs=obs, reward=inner.reward, done=inner.done, metrics={}, info={})

    def reset(self, rng: jax.Array) -> State:
        return self._wrap(self.playground.reset(rng))

    def step(self, state: State, action: jax.Array) -> State:
        return self._wrap(self.playground.step(state.pipeline_state, action))

    @property
    def observation_size(self) -> int:
        return observation_size(self)

    @property
    def action_size(self) -> int:
        return self.playground.action_size

    @property
    def backend(self) -> str:
        return "mjx"

    @property
    def mj_model(self):
        return self.playground.mj_model

    @property
    def dt(self) -> float:
        return self.playground.dt


def check_env(env) -> None:
    """ConfigError with one sentence unless `env` has brax's `Env` interface and its states the fields the trainer
    reads: a vector observation, a scalar reward and done. Traces one reset and one step, runs nothing."""
    missing = [name for name in ("reset", "step") if not callable(getattr(env, name, None))]
    if missing or not isinstance(getattr(env, "action_size", None), int):
        what = ", ".join(missing + ([] if isinstance(getattr(env, "action_size", None), int) else ["action_size"]))
        raise ConfigError(f"the environment object {type(env).__name__} lacks {what}; it needs brax's Env interface: "
                          "reset(key) -> state, step(state, action) -> state and an integer action_size.")
    try:
        first = jax.eval_shape(env.reset, jax.random.PRNGKey(0))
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
    return jax.eval_shape(env.reset, jax.random.PRNGKey(0)).obs.shape[-1]


def _strong(tree):
    """Drop weak types, so a reset state and a stepped state have one type (else jit compiles twice)."""
    return jax.tree.map(lambda x: jax.lax.convert_element_type(x, x.dtype), tree)


@struct.dataclass
class EnvState:
    """A batch of `E` environments: the task states plus the episode bookkeeping, all with leading axis [E]."""

    inner: State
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
def fresh_states(env: Env, key: jax.Array, num_envs: int) -> State:
    """New random initial states [E] for the envs whose episodes end (`step`'s `fresh`)."""
    return _strong(jax.vmap(env.reset)(jax.random.split(key, num_envs)))


def step(
    env: Env, state: EnvState, action: jax.Array, fresh: State, episode_length: int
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
