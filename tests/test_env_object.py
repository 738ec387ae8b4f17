"""An environment object of the user's own: trained, evaluated, and refused with one sentence when it lacks the
interface."""

import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.base import Env, State

from ppn_jax import Config, ConfigError, tasks, train_run
from ppn_jax.evaluate import evaluate_agents
from ppn_jax.policy import load_agents


class Point(Env):
    """A point pushed toward the origin: the guide's example of an environment object of one's own."""

    observation_size, action_size, backend = 2, 2, "jax"

    def reset(self, key):
        x = jax.random.uniform(key, (2,), minval=-1.0, maxval=1.0)
        return State(pipeline_state=x, obs=x, reward=jnp.zeros(()), done=jnp.zeros(()), metrics={}, info={})

    def step(self, state, action):
        x = state.pipeline_state + 0.1 * action
        return state.replace(pipeline_state=x, obs=x, reward=-jnp.sum(x**2), done=jnp.zeros(()))


@pytest.mark.full  # training, a resume and an evaluation through the command's path
def test_an_env_object_trains_resumes_and_evaluates(tmp_path):
    config = Config(task="point", num_envs=16, unroll_length=32, num_minibatches=4, episode_length=50,
                    total_steps=16 * 32 * 12, seeds=2, run_dir=str(tmp_path), run_name="point", eval_episodes=2,
                    progress=False)
    summary = train_run(config, env=Point())
    # standing still scores 50 x E|x|^2 = -33 on average; the trained policy heads for the origin
    assert summary["eval_mean_return"] > -20.0
    agents = load_agents(summary["run_dir"])
    report = evaluate_agents(agents, "mpc", 1, 2, True, env=Point())
    assert np.isfinite(report["mean_return"]) and sorted(report["mean_return_by_seed"]) == ["0", "1"]
    with pytest.raises(ConfigError, match="is not accepted"):  # without its env object the label names no task
        tasks.make_env(agents.config.task)


class NoStep:
    action_size = 1

    def reset(self, key):
        return State(pipeline_state=None, obs=jnp.zeros(2), reward=jnp.zeros(()), done=jnp.zeros(()), metrics={},
                     info={})


class ImageObs(Point):
    def reset(self, key):
        return super().reset(key).replace(obs=jnp.zeros((4, 4)))


@pytest.mark.parametrize("env, message", [(NoStep(), "lacks step"), (ImageObs(), "needs a vector observation"),
                                          (object(), "lacks reset, step, action_size")])
def test_a_bad_env_object_gets_one_sentence_and_nothing_is_created(tmp_path, env, message):
    config = Config(task="mine", run_dir=str(tmp_path / "runs"), run_name="x", progress=False)
    with pytest.raises(ConfigError, match=message):
        train_run(config, env=env)
    assert not os.path.exists(tmp_path / "runs")
