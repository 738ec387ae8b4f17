"""Checkpoints, exact resume, interruption, bad input, non-finite stops, load_policy and the evaluation command.

All on the toy task through the real command: as subprocesses where signals, a killed save or a fresh process are
what is tested, in this process (`cli.main`, `evaluate.main`) where the exit code and stderr suffice.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import jax
import numpy as np
import orbax.checkpoint as ocp
import pytest

from ppn_jax import checkpoint, cli, evaluate, runlog

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# 16 iterations of 512 steps: the toy policy balances by then (the evaluation test below relies on it)
TOY = ["--config", os.path.join(ROOT, "configs/toy_balance_ppn_d2.yaml"), "--total_steps", str(512 * 16),
       "--iterations_per_chunk", "2", "--checkpoint_every", "4", "--keep_checkpoints", "2", "--progress", "false"]


def command(*args, script=None, **kwargs):
    argv = [sys.executable, "-c", script, *args] if script else [sys.executable, os.path.join(ROOT, "train.py"), *args]
    return subprocess.run(argv, capture_output=True, text=True, cwd=ROOT, timeout=600, **kwargs)


def in_process(capsys, *args):
    """(exit code, stderr) of the training command run in this process."""
    code = cli.main(list(args))
    return code, capsys.readouterr().err


def raw_state(run_dir, iteration):
    manager = ocp.CheckpointManager(checkpoint.checkpoint_dir(run_dir),
                                    options=ocp.CheckpointManagerOptions(read_only=True), item_names=("state", "meta"))
    try:
        return manager.restore(iteration, args=ocp.args.Composite(state=ocp.args.StandardRestore())).state  # flat
    finally:
        manager.close()


def rows_without_time(run_dir):
    rows = runlog.read_metrics(os.path.join(run_dir, "metrics.jsonl"))
    return [{k: v for k, v in row.items() if k != "wall_s"} for row in rows]


def snapshot(folder):
    """Every file under folder with its size and modification time."""
    out = {}
    for dirpath, _, files in os.walk(folder):
        for name in files:
            path = os.path.join(dirpath, name)
            out[path] = (os.path.getsize(path), os.path.getmtime(path))
    return out


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    """A toy run of 16 iterations, uninterrupted."""
    folder = tmp_path_factory.mktemp("runs")
    result = command(*TOY, "--run_dir", str(folder), "--run_name", "whole")
    assert result.returncode == 0, result.stderr[-2000:]
    return str(folder / "whole")


def test_checkpoints_keep_the_last_k(finished_run):
    assert checkpoint.saved_iterations(finished_run) == [12, 16]


def test_sigterm_then_resume_gives_the_uninterrupted_run_bit_for_bit(finished_run, tmp_path):
    proc = subprocess.Popen([sys.executable, os.path.join(ROOT, "train.py"), *TOY, "--run_dir", str(tmp_path),
                             "--run_name", "cut"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    metrics = tmp_path / "cut" / "metrics.jsonl"
    deadline = time.time() + 300
    while not (metrics.exists() and metrics.read_text().count("\n") >= 1) and time.time() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err[-2000:]
    run = str(tmp_path / "cut")
    assert "Resume with: python train.py --resume" in err
    saved = checkpoint.saved_iterations(run)
    assert saved, f"no checkpoint listed in {os.listdir(os.path.join(run, 'checkpoints'))}; stderr: {err[-3000:]}"
    stopped_at = saved[-1]
    assert stopped_at < 16  # really interrupted
    assert max(r["iteration"] for r in runlog.read_metrics(str(metrics))) == stopped_at
    assert not os.path.exists(os.path.join(run, "summary.json"))

    result = command("--resume", run)
    assert result.returncode == 0, result.stderr[-2000:]
    whole, resumed = raw_state(finished_run, 16), raw_state(run, 16)
    for a, b in zip(jax.tree.leaves(whole), jax.tree.leaves(resumed), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert rows_without_time(run) == rows_without_time(finished_run)


def test_resume_refuses_overrides_that_change_the_program(finished_run, capsys):
    code, err = in_process(capsys, "--resume", finished_run, "--num_envs", "8")
    assert code == 2
    assert "num_envs cannot be changed when resuming" in err


@pytest.mark.parametrize(("field", "edit"), [("learning_rate", 0.3), ("seed", 5), ("depth", 3), ("num_epochs", 2)])
def test_resume_refuses_a_hand_edited_config_yaml(finished_run, tmp_path, capsys, field, edit):
    """config.yaml edited between save and resume: the checkpoint's own record wins, and the resume is refused with
    the field and both values, leaving every file as it was."""
    import yaml

    run = str(tmp_path / "edited")
    shutil.copytree(finished_run, run)
    path = os.path.join(run, "config.yaml")
    with open(path) as f:
        values = yaml.safe_load(f)
    saved = values[field]
    values[field] = edit
    with open(path, "w") as f:
        yaml.safe_dump(values, f, sort_keys=False)
    before = snapshot(run)
    code, err = in_process(capsys, "--resume", run, "--total_steps", str(512 * 20))
    assert code == 2, err
    assert f"{field}={edit!r} differs from {saved!r}, the value the checkpoint in {run} was trained with" in err
    assert snapshot(run) == before


def test_resume_may_extend_the_run(finished_run, tmp_path):
    run = str(tmp_path / "longer")
    shutil.copytree(finished_run, run)
    result = command("--resume", run, "--total_steps", str(512 * 20))
    assert result.returncode == 0, result.stderr[-2000:]
    assert checkpoint.saved_iterations(run)[-1] == 20
    rows = runlog.read_metrics(os.path.join(run, "metrics.jsonl"))
    assert max(r["iteration"] for r in rows) == 20
    # The learning rate anneals over the run's length: 16 iterations before the resume, 20 after it.
    rates = {r["iteration"]: r["learning_rate"] for r in rows}
    lr = rates[1]
    np.testing.assert_allclose([rates[16], rates[17], rates[20]], [lr * (1 - 15 / 16), lr * (1 - 16 / 20),
                                                                   lr * (1 - 19 / 20)], rtol=1e-5)


def damage_truncate(run):
    state_dir = os.path.join(checkpoint.checkpoint_dir(run), "16", "state")
    files = [os.path.join(d, f) for d, _, fs in os.walk(state_dir) for f in fs]
    biggest = max(files, key=os.path.getsize)
    with open(biggest, "r+b") as f:
        f.truncate(os.path.getsize(biggest) // 2)


def damage_garbage(run):
    meta_dir = os.path.join(checkpoint.checkpoint_dir(run), "16", "meta")
    for d, _, fs in os.walk(meta_dir):
        for f in fs:
            with open(os.path.join(d, f), "w") as out:
                out.write("\x00garbage{")


def damage_record(run):
    """One digit of the checkpoint's JSON record changed, the file still valid JSON."""
    meta_dir = os.path.join(checkpoint.checkpoint_dir(run), "16", "meta")
    for d, _, fs in os.walk(meta_dir):
        for f in fs:
            path = os.path.join(d, f)
            with open(path) as file:
                text = file.read()
            if '"total_steps": 8192' in text:
                with open(path, "w") as out:
                    out.write(text.replace('"total_steps": 8192', '"total_steps": 8193'))
                return
    raise AssertionError("no record found")


def damage_other_task(run):
    path = os.path.join(run, "config.yaml")
    with open(path) as f:
        text = f.read().replace("task: toy_balance", "task: inverted_pendulum")
    with open(path, "w") as f:
        f.write(text)


def damage_config(run):
    with open(os.path.join(run, "config.yaml"), "w") as f:
        f.write("task: [toy_balance\n")


def damage_no_checkpoints(run):
    shutil.rmtree(checkpoint.checkpoint_dir(run))


@pytest.mark.parametrize(("damage", "message"), [
    (damage_truncate, "is damaged"),
    (damage_garbage, "is damaged"),
    (damage_record, "is damaged (its record (config, sizes, step counts) does not match its checksum)"),
    (damage_other_task, "was made with task='toy_balance', but this run has task='inverted_pendulum'"),
    (damage_config, "does not parse as YAML"),
    (damage_no_checkpoints, "has no checkpoint to resume from"),
])
def test_bad_run_directory_gives_one_sentence_and_touches_nothing(finished_run, tmp_path, damage, message, capsys):
    run = str(tmp_path / "damaged")
    shutil.copytree(finished_run, run)
    damage(run)
    before = snapshot(run)
    code, err = in_process(capsys, "--resume", run, "--total_steps", str(512 * 20), "--progress", "false")
    assert code == 2, err[-2000:]
    assert message in err and "Traceback" not in err
    assert snapshot(run) == before


def test_missing_run_directory(tmp_path, capsys):
    code, err = in_process(capsys, "--resume", str(tmp_path / "nothing"))
    assert code == 2 and "does not exist" in err


KILL_MID_SAVE = """
import os, sys
from orbax.checkpoint._src.path import atomicity
from ppn_jax import cli
original = atomicity.AtomicRenameTemporaryPath.finalize
async def finalize(self):
    if os.path.basename(str(self._final_path)) == "8":
        os._exit(9)  # dies after writing the second checkpoint's files, before committing it
    return await original(self)
atomicity.AtomicRenameTemporaryPath.finalize = finalize
sys.exit(cli.main(sys.argv[1:]))
"""


def test_a_save_killed_midway_leaves_the_previous_checkpoint_loadable(tmp_path):
    result = command(*TOY, "--run_dir", str(tmp_path), "--run_name", "killed", script=KILL_MID_SAVE)
    assert result.returncode == 9
    run = str(tmp_path / "killed")
    assert checkpoint.saved_iterations(run) == [4]
    resumed = command("--resume", run, "--total_steps", str(512 * 8))  # as far as the killed save reached
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert checkpoint.saved_iterations(run) == [4, 8]


NAN_REWARDS = """
import sys
import jax.numpy as jnp
from ppn_jax import cli, envs
original = envs.ToyBalance.step
envs.ToyBalance.step = lambda self, state, action: original(self, state, action).replace(
    reward=jnp.full((), jnp.nan))
sys.exit(cli.main(sys.argv[1:]))
"""


def test_non_finite_loss_stops_naming_iteration_and_seed_and_keeps_the_last_good_checkpoint(finished_run, tmp_path):
    run = str(tmp_path / "nan")
    shutil.copytree(finished_run, run)
    before = checkpoint.saved_iterations(run)
    result = command("--resume", run, "--total_steps", str(512 * 24), script=NAN_REWARDS)
    assert result.returncode == 1, result.stderr[-2000:]
    assert "non-finite loss or parameters at iteration 17, seed 0" in result.stderr
    assert "the last good checkpoint is iteration 16" in result.stderr
    assert checkpoint.saved_iterations(run) == before
    assert "saved in" not in result.stderr  # no healthy run was left to save, and no line says otherwise


LOAD_POLICY = """
import sys, numpy as np, jax
from ppn_jax import load_policy
data = np.load(sys.argv[2])
act = jax.jit(load_policy(sys.argv[1], seed=0))
np.save(sys.argv[3], np.asarray(act(data["obs"])))
"""


def test_load_policy_in_a_fresh_process_reproduces_the_training_time_policy(finished_run, tmp_path):
    from ppn_jax import normalize, parallel
    from ppn_jax.rundir import resume_config
    from ppn_jax.starts import restore
    from ppn_jax.trainer import make_train

    config = resume_config(finished_run, {})
    trainer = make_train(config)
    state, _ = restore(trainer, config, finished_run, parallel.plan(config.replace(parallel="none"), 1))
    obs = np.random.default_rng(0).uniform(-1, 1, size=(32, 2)).astype(np.float32)
    p = jax.tree.map(lambda x: x[0], state.params["net"])
    stats = jax.tree.map(lambda x: x[0], state.obs_stats)
    net = trainer.network
    expected = np.clip(net.policy_mean(p, net.encode(p, normalize.normalize(stats, obs, 10.0))), -1, 1)
    np.savez(tmp_path / "obs.npz", obs=obs)
    result = command(finished_run, str(tmp_path / "obs.npz"), str(tmp_path / "actions.npy"), script=LOAD_POLICY)
    assert result.returncode == 0, result.stderr[-2000:]
    np.testing.assert_allclose(np.load(tmp_path / "actions.npy"), expected, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("mode", ["mpc", "trajectory", "repeat"])
def test_evaluation_command_writes_its_json(finished_run, mode, capsys):
    code = evaluate.main([finished_run, "--episodes", "3", "--mode", mode, "--deterministic"])
    assert code == 0, capsys.readouterr().err[-2000:]
    with open(os.path.join(finished_run, f"eval_{mode}_d2_deterministic.json")) as f:
        report = json.load(f)
    assert report["mode"] == mode and report["depth"] == 2 and report["episodes"] == 3
    assert len(report["returns_by_seed"]["0"]) == 3 and report["iteration"] == 16
    assert report["mean_return"] > 50  # the trained toy policy balances in every mode
    assert set(report) >= {"mean_return_by_seed", "std_return", "lengths_by_seed", "deterministic"}


def test_round_trip_of_an_mjx_training_state_with_empty_arrays(tmp_path):
    """MJX data holds zero-size arrays, which orbax cannot save; they must come back all the same."""
    from ppn_jax import Config
    from ppn_jax.trainer import make_train

    config = Config(task="inverted_pendulum", num_envs=2, unroll_length=8, num_minibatches=2, seeds=2)
    trainer = make_train(config)
    keys = jax.vmap(jax.random.PRNGKey)(np.arange(2))
    state = jax.jit(jax.vmap(trainer.init))(keys)
    assert any(leaf.size == 0 for leaf in jax.tree.leaves(state))
    saver = checkpoint.Saver(str(tmp_path), keep=1)
    saver.save(7, state, checkpoint.describe(config, 11, 3, 7))
    saver.close()
    restored = checkpoint.restore_state(str(tmp_path), 7, jax.eval_shape(jax.vmap(trainer.init), keys))
    assert jax.tree.structure(restored) == jax.tree.structure(state)
    for a, b in zip(jax.tree.leaves(state), jax.tree.leaves(restored), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_sigterm_during_set_up_stops_before_training_with_a_resumable_checkpoint(tmp_path):
    proc = subprocess.Popen([sys.executable, os.path.join(ROOT, "train.py"), *TOY, "--run_dir", str(tmp_path),
                             "--run_name", "early"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=ROOT)
    lines = []
    for line in proc.stderr:  # "run directory ..." is printed just before the training program compiles
        lines.append(line)
        if line.startswith("run directory"):
            proc.send_signal(signal.SIGTERM)
            break
    _, err = proc.communicate(timeout=300)
    err = "".join(lines) + err
    assert proc.returncode == 0, err[-2000:]
    assert "stopped by SIGTERM after iteration 0" in err
    run = str(tmp_path / "early")
    assert checkpoint.saved_iterations(run) == [0]
    result = command("--resume", run, "--total_steps", str(512 * 4))
    assert result.returncode == 0, result.stderr[-2000:]
    assert checkpoint.saved_iterations(run) == [0, 4]


ABANDONED_READS = """
import gc, sys
from ppn_jax import checkpoint

class Suspend:
    def __await__(self):
        yield

def dropped(name):
    async def read():
        try:
            await Suspend()
        finally:
            raise RuntimeError(name)

    coroutine = read()
    coroutine.send(None)
    del coroutine
    gc.collect()

dropped("before_any_failure")  # shown: nothing failed yet
try:
    checkpoint.read_meta(sys.argv[1], 0)  # a failed restore leaves its hook in place
except checkpoint.CheckpointError:
    pass
dropped("_read_array_index_and_device_put")  # orbax's own, abandoned by the failed read
dropped("somebody_elses_coroutine")
"""


def test_errors_of_orbax_reads_abandoned_by_a_failed_restore_are_not_printed(tmp_path):
    """Python reports an exception raised while a dropped coroutine closes. Once a restore has failed (the
    CheckpointError said so), every such leftover is hidden, orbax's by whatever name; before, they are shown."""
    run = tmp_path / "run"
    (run / checkpoint.CHECKPOINT_DIR / "0").mkdir(parents=True)  # looks like a checkpoint, holds nothing
    result = subprocess.run([sys.executable, "-c", ABANDONED_READS, str(run)], capture_output=True, text=True,
                            cwd=ROOT, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "before_any_failure" in result.stderr
    assert "_read_array_index_and_device_put" not in result.stderr and "somebody_elses_coroutine" not in result.stderr


AFTER_A_FAILED_READ = """
import atexit, sys
from ppn_jax import checkpoint
atexit.register(print, "interpreter shutdown")  # stands for the abandoned reads' leftover errors
if sys.argv[1] == "failed":
    try:
        checkpoint.read_meta(sys.argv[2], 0)
    except checkpoint.CheckpointError as e:
        print(f"error: {e}", file=sys.stderr)
checkpoint.exit_command(int(sys.argv[3]))
"""


@pytest.mark.parametrize("case", ["failed", "fine"])
def test_a_command_exits_without_the_interpreter_shutdown_only_after_a_failed_restore(tmp_path, case):
    """A failed restore leaves orbax reading the checkpoint's other arrays in its threads; their errors would be
    printed during the interpreter's shutdown, so exit_command skips it then (and only then), keeping our output."""
    run = tmp_path / "run"
    (run / checkpoint.CHECKPOINT_DIR / "0").mkdir(parents=True)  # looks like a checkpoint, holds nothing
    code = 2 if case == "failed" else 0
    result = subprocess.run([sys.executable, "-c", AFTER_A_FAILED_READ, case, str(run), str(code)],
                            capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert result.returncode == code, result.stderr[-2000:]
    assert ("interpreter shutdown" in result.stdout) == (case == "fine")
    assert ("is damaged" in result.stderr) == (case == "failed")


def test_a_save_orbax_did_not_commit_is_an_error(tmp_path, monkeypatch):
    saver = checkpoint.Saver(str(tmp_path), keep=2)
    try:
        saver.save(1, {"w": np.ones(3)}, {"iteration": 1})
        assert checkpoint.saved_iterations(str(tmp_path)) == [1]
        monkeypatch.setattr(saver._manager, "save", lambda *args, **kwargs: False)  # as if the commit were lost
        with pytest.raises(checkpoint.CheckpointError, match="checkpoint 2 .* was not committed"):
            saver.save(2, {"w": np.ones(3)}, {"iteration": 2})
    finally:
        saver.close()
