"""The MJX tasks brax lacks, and MuJoCo Playground's environments behind brax's `Env` interface.

Swimmer, which brax offers only on its `generalized` backend (broken on current jax), is brax's own swimmer model
stepped on MJX with brax's observation and reward. `PlaygroundEnv` adapts Playground's states and observations.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ppn_jax import envs, quiet

with quiet.mjx_import():
    from brax.envs.base import Env, PipelineEnv, State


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
        return envs.observation_size(self)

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
