"""Every kind of task: names checked without JAX, brax's whole MJX registry, MuJoCo Playground, an env object."""

import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import pytest

from ppn_jax import Config, ConfigError, make_train, tasks

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TINY = dict(num_envs=4, unroll_length=8, num_minibatches=2, num_epochs=1, hidden_size=16, episode_length=50,
            total_steps=64, iterations_per_chunk=1, seeds=1, algo="ppn", depth=2)


def test_names_are_checked_without_importing_jax():
    code = ("import sys; from ppn_jax import config, tasks; "
            "config.validate(config.Config(task='playground/CheetahRun')); tasks.check_name('pusher'); "
            "assert 'jax' not in sys.modules and 'brax' not in sys.modules, sorted(sys.modules)")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
    for bad in ("reacherx", "playground/", "playground/../x", "gym/Hopper"):
        with pytest.raises(ConfigError, match="is not accepted"):
            tasks.check_name(bad)
    tasks.check_name("my-env.v1", own_env=True)
    with pytest.raises(ConfigError, match="is not accepted"):
        tasks.check_name("two words", own_env=True)


def test_brax_tasks_are_brax_registry():
    """BRAX_TASKS (kept by hand, so names are checked without importing brax) is brax's whole registry beside the
    paper's tasks; swimmer is ours on MJX."""
    from brax import envs as brax_envs

    assert set(tasks.BRAX_TASKS) | set(tasks.PAPER_TASKS) == set(brax_envs._envs)


@pytest.mark.parametrize("task", ["reacher", "pusher", "humanoidstandup", "playground/CartpoleBalance",
                                  "gym/InvertedPendulum-v4"])
def test_more_tasks_train_an_iteration(task):
    trainer = make_train(Config(task=task, **TINY))
    state, metrics = jax.jit(trainer.iteration)(trainer.init(jax.random.PRNGKey(0)))
    assert all(bool(jnp.all(jnp.isfinite(x))) for x in jax.tree.leaves(metrics.loss))
    assert state.rollout.env_state.obs.shape == (4, trainer.obs_size)
    assert trainer.action_size == {"reacher": 2, "pusher": 7, "humanoidstandup": 17}.get(task, 1)


def test_unknown_playground_name_and_missing_extra(monkeypatch):
    with pytest.raises(ConfigError, match="has no environment 'Nope'"):
        tasks.make_env("playground/Nope")
    monkeypatch.setitem(sys.modules, "mujoco_playground", None)  # as if the extra were not installed
    with pytest.raises(ConfigError, match=r"pip install 'ppn_jax\[playground\]'"):
        tasks.make_env.__wrapped__("playground/CheetahRun")
    assert "not installed" in tasks.listing()


def test_list_tasks_and_unknown_names_at_the_command(tmp_path):
    run = lambda *args: subprocess.run([sys.executable, "train.py", *args], cwd=ROOT, capture_output=True, text=True)
    listed = run("--list_tasks")
    assert listed.returncode == 0 and "humanoidstandup" in listed.stdout and "playground/CheetahRun" in listed.stdout
    for name, message in (("reacherx", "task='reacherx' is not accepted"),
                          ("playground/Nope", "MuJoCo Playground has no environment 'Nope'")):
        out = run("--task", name, "--run_dir", str(tmp_path), "--run_name", "x")
        assert out.returncode == 2 and out.stdout == ""
        assert out.stderr.strip().splitlines() == [f"error: {out.stderr.split('error: ', 1)[1].strip()}"]
        assert message in out.stderr
    assert os.listdir(tmp_path) == []
