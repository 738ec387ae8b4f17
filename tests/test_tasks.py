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
    code = ("import sys; from ppn_jax import config, tasks, validation; "
            "validation.validate(config.Config(task='playground/CheetahRun')); tasks.check_name('pusher'); "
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


@pytest.mark.full  # MuJoCo Playground's own family; its compile alone takes about 20 s on 2 cores
def test_a_playground_task_trains_an_iteration():
    trainer = make_train(Config(task="playground/CartpoleBalance", **TINY))
    state, metrics = jax.jit(trainer.iteration)(jax.jit(trainer.init)(jax.random.PRNGKey(0)))
    assert all(bool(jnp.all(jnp.isfinite(x))) for x in jax.tree.leaves(metrics.loss))
    assert state.rollout.env_state.obs.shape == (4, trainer.obs_size)
    assert trainer.action_size == 1


@pytest.mark.parametrize("task", [pytest.param("reacher", marks=pytest.mark.slow),
                                  pytest.param("pusher", marks=pytest.mark.full),
                                  pytest.param("humanoidstandup", marks=pytest.mark.slow), "gym/InvertedPendulum-v4",
                                  pytest.param("gym/Humanoid-v4:newton4_euler", marks=pytest.mark.slow)])
def test_more_tasks_trace_an_iteration(task):
    """brax's own tasks and the gym/ tasks build a training iteration. Traced, not compiled: what runs is brax's
    code and the env layer, which test_envs.py and test_command.py run on other MJX tasks, and the gym/ models,
    which test_gym_tasks.py steps."""
    trainer = make_train(Config(task=task, **TINY))
    state = jax.eval_shape(trainer.init, jax.random.PRNGKey(0))
    after, metrics = jax.eval_shape(trainer.iteration, state)
    assert after.rollout.env_state.obs.shape == (4, trainer.obs_size) and metrics.loss.total.shape == ()
    assert trainer.action_size == {"reacher": 2, "pusher": 7, "gym/InvertedPendulum-v4": 1}.get(task, 17)


def test_gym_variants_are_named_and_change_only_the_solver_options():
    pytest.importorskip("gymnasium")
    from ppn_jax import gym_tasks

    assert tuple(gym_tasks.VARIANTS) == tuple(tasks.GYM_VARIANTS)
    tasks.check_name("gym/Ant-v4:newton4")
    for bad in ("gym/Ant-v4:fast", "gym/Ant-v4:", "hopper:newton4"):
        with pytest.raises(ConfigError, match="is not accepted"):
            tasks.check_name(bad)
    assert tasks.slug("gym/Ant-v4:newton4") == "gym-Ant-v4-newton4"
    plain, fast = tasks.make_env("gym/Hopper-v4"), tasks.make_env("gym/Hopper-v4:newton4_euler")
    assert (plain.mj_model.opt.iterations, plain.mj_model.opt.integrator) == (100, 1)  # RK4
    assert (fast.mj_model.opt.iterations, fast.mj_model.opt.ls_iterations, fast.mj_model.opt.integrator) == (4, 4, 0)
    assert plain.mj_model.opt.timestep == fast.mj_model.opt.timestep and plain.spec == fast.spec


def test_unknown_playground_name_and_missing_extra(monkeypatch):
    with pytest.raises(ConfigError, match="has no environment 'Nope'"):
        tasks.make_env("playground/Nope")
    monkeypatch.setitem(sys.modules, "mujoco_playground", None)  # as if the extra were not installed
    with pytest.raises(ConfigError, match=r"pip install 'ppn_jax\[playground\]'"):
        tasks.make_env.__wrapped__("playground/CheetahRun")
    assert "not installed" in tasks.listing()


def test_list_tasks_and_unknown_names_at_the_command(tmp_path, capsys):
    from ppn_jax import cli

    assert cli.main(["--list_tasks"]) == 0
    listed = capsys.readouterr().out
    assert "humanoidstandup" in listed and "playground/CheetahRun" in listed
    assert ":newton4_euler: newton4, and the semi-implicit Euler integrator" in listed
    for name, message in (("reacherx", "task='reacherx' is not accepted"),
                          ("playground/Nope", "MuJoCo Playground has no environment 'Nope'")):
        code = cli.main(["--task", name, "--run_dir", str(tmp_path), "--run_name", "x"])
        out, err = capsys.readouterr()
        assert code == 2 and out == ""
        assert err.strip().splitlines() == [f"error: {err.split('error: ', 1)[1].strip()}"]
        assert message in err
    assert os.listdir(tmp_path) == []


def test_the_shipped_playground_names_are_its_registry():
    """Names are checked and listed from the shipped list, without importing Playground's registry (seconds)."""
    pytest.importorskip("mujoco_playground")
    assert tasks.registry_families() == tasks.PLAYGROUND_FAMILIES


def test_listing_and_checking_a_playground_name_take_no_registry_import():
    import time

    begin = time.perf_counter()
    result = subprocess.run([sys.executable, os.path.join(ROOT, "train.py"), "--list_tasks"], capture_output=True,
                            text=True, cwd=ROOT, timeout=120)
    assert result.returncode == 0 and "playground/CheetahRun" in result.stdout
    code = ("import sys; from ppn_jax import tasks; tasks.check_name('playground/CheetahRun'); tasks.listing(); "
            "assert 'mujoco_playground' not in sys.modules and 'mujoco' not in sys.modules, sorted(sys.modules)")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
    assert time.perf_counter() - begin < 10  # two interpreter starts; the registry import alone took 7-14 s
