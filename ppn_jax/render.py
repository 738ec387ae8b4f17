"""Episodes drawn: one deterministic episode's MJX states, as brax's HTML viewer or an MP4 through MuJoCo's renderer.

MuJoCo picks its GL backend when it is first imported, so `process.prepare_process` sets MUJOCO_GL=egl (unless
set) before ppn_jax imports mujoco: headless machines (servers, Colab) have EGL, a GPU's or Mesa's, and no display.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ppn_jax import envs, quiet
from ppn_jax.networks import Network, act


def episode_states(env, net: Network, params, obs_stats, key, *, episode_length: int, obs_clip=10.0):
    """One deterministic episode (the policy mean on the real state) of a single env from a reset drawn with `key`:
    (pipeline states stacked [T, ...], its length)."""
    env_state = envs.reset(env, key, 1)
    first_state = env_state.inner

    def one_step(carry, _):
        env_state, alive = carry
        action = jnp.clip(act(net, params, obs_stats, env_state.obs, obs_clip), -1.0, 1.0)
        env_state, result = envs.step(env, env_state, action, first_state, episode_length)
        pipeline_state = jax.tree.map(lambda x: x[0], env_state.inner.pipeline_state)
        return (env_state, alive & ~(result.terminated[0] | result.truncated[0])), (pipeline_state, alive)

    _, (states, alive) = jax.lax.scan(one_step, (env_state, jnp.array(True)), None, length=episode_length)
    return states, jnp.sum(alive)


def can_render_html(env) -> bool:
    """brax's HTML viewer draws brax's systems; Playground's and a user's environments have none."""
    return hasattr(env, "sys")


def _mj_model(env):
    return env.mj_model if hasattr(env, "mj_model") else env.sys.mj_model


def _physics(states):
    """The MJX data of stacked states: Playground's states hold it in `data`; brax's MJX states are MJX data."""
    return getattr(states, "data", states)


def render_html(env, states, length: int) -> str:
    """brax's HTML viewer (three.js, loaded from a CDN by the browser) of the first `length` stacked states of a
    brax environment (`can_render_html`)."""
    from brax.io import html

    frames = [jax.tree.map(lambda x, t=t: x[t], states) for t in range(length)]
    return html.render(env.sys, frames)


def render_mp4(env, states, length: int, path: str, width: int = 480, height: int = 360) -> None:
    """An MP4 of the first `length` stacked states through MuJoCo's renderer (needs GL and imageio-ffmpeg).

    The camera tracks the first body, so a running agent stays in view.
    """
    import imageio.v2 as imageio
    import mujoco

    model = _mj_model(env)
    data = mujoco.MjData(model)
    camera = mujoco.MjvCamera()
    mujoco.mjv_defaultFreeCamera(model, camera)
    camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    camera.trackbodyid = 1
    camera.distance, camera.elevation = 4.0, -15.0
    renderer = mujoco.Renderer(model, height, width)
    frames = []
    try:
        physics = _physics(states)
        q, qd = np.asarray(physics.qpos), np.asarray(physics.qvel)
        for t in range(length):
            data.qpos[:], data.qvel[:] = q[t], qd[t]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera)
            frames.append(renderer.render())
    finally:
        renderer.close()
    with quiet.subprocess_fork():  # imageio's ffmpeg
        imageio.mimwrite(path, frames, fps=max(1, round(1.0 / float(env.dt))), macro_block_size=8)
