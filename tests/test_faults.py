"""Fault injection: a run directory is never silently mixed, corrupted or misreported.

Each case, a careful user's mistake or a failing file system, gives one sentence, the right exit code, and leaves
the directory as it was (or, for --overwrite, as a fresh run). The command runs in this process (`cli.main`) where
its exit code and stderr suffice, and as a subprocess where the real process matters (a full disk's output).
"""

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest
import yaml

from ppn_jax import checkpoint, cli, evaluate, rundir, runlog, specs, sweep
from ppn_jax.config import ConfigError
from ppn_jax.policy import load_policy

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# 4 iterations of 512 steps in 2 chunks, a checkpoint after each: checkpoints 2 and 4.
TOY = ["--config", os.path.join(ROOT, "configs/toy_balance_ppn_d2.yaml"), "--total_steps", "2048",
       "--iterations_per_chunk", "2", "--checkpoint_every", "2", "--progress", "false"]


def train(capsys, *args):
    """(exit code, stderr) of the training command run in this process; a new run of the toy config."""
    code = cli.main([*TOY, *args])
    return code, capsys.readouterr().err


def resume(capsys, run_dir, *args):
    """(exit code, stderr) of `train.py --resume run_dir ...` run in this process."""
    code = cli.main(["--resume", run_dir, "--progress", "false", *args])
    return code, capsys.readouterr().err


def read(path):
    with open(path) as f:
        return f.read()


def snapshot(folder):
    """Every file under folder with its size, modification time and bytes' hash (metadata alone can miss a change)."""
    out = {}
    for dirpath, _, files in os.walk(folder):
        for name in files:
            path = os.path.join(dirpath, name)
            with open(path, "rb") as f:
                out[path] = (os.path.getsize(path), os.path.getmtime(path), hash(f.read()))
    return out


def one_sentence(err):
    lines = [line for line in err.strip().splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and "Traceback" not in err, err[-3000:]
    return lines[0]


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A finished one-seed toy run with checkpoints 2 and 4."""
    folder = tmp_path_factory.mktemp("faults")
    assert cli.main([*TOY, "--run_dir", str(folder), "--run_name", "base"]) == 0
    return str(folder / "base")


@pytest.fixture
def run(base, tmp_path):
    """A private copy of the base run."""
    path = str(tmp_path / "run")
    shutil.copytree(base, path)
    return path


def test_a_new_run_refuses_a_directory_that_holds_a_run_unless_told_to_replace_it(run, capsys):
    parent, name = os.path.split(run)
    before = snapshot(run)
    code, err = train(capsys, "--run_dir", parent, "--run_name", name, "--seed", "5", "--total_steps", "1024")
    assert code == 2 and "already holds a run" in one_sentence(err) and f"--resume {run}" in err
    assert snapshot(run) == before

    code, err = train(capsys, "--run_dir", parent, "--run_name", name, "--seed", "5", "--total_steps", "1024",
                      "--overwrite")
    assert code == 0, err[-3000:]
    assert yaml.safe_load(read(os.path.join(run, "config.yaml")))["seed"] == 5
    assert checkpoint.saved_iterations(run) == [2]  # the old run's checkpoint 4 is gone, not mixed in
    rows = runlog.read_metrics(os.path.join(run, "metrics.jsonl"))
    assert {r["seed"] for r in rows} == {5} and [r["iteration"] for r in rows] == [1, 2]


def test_a_second_process_on_a_run_directory_is_refused_at_once(run, capsys):
    before = snapshot(run)
    lock = rundir.claim(run, "resume")  # as a training process holds it
    try:
        code, err = resume(capsys, run, "--total_steps", "4096")
        assert code == 2 and "is in use by another training process" in one_sentence(err)
        parent, name = os.path.split(run)
        code, err = train(capsys, "--run_dir", parent, "--run_name", name, "--overwrite")
        assert code == 2 and "is in use by another training process" in one_sentence(err)
    finally:
        lock.release()
    assert snapshot(run) == before
    rundir.claim(run, "resume").release()  # released with its holder


@pytest.mark.full  # training subprocesses
def test_two_training_processes_never_share_a_run_directory(tmp_path, capsys):
    """A real second process: while one trains into runs/twice, another asked to replace it is refused at once."""
    first = subprocess.Popen([sys.executable, os.path.join(ROOT, "train.py"), *TOY, "--total_steps", str(512 * 400),
                              "--run_dir", str(tmp_path), "--run_name", "twice"], cwd=ROOT,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    metrics = tmp_path / "twice" / "metrics.jsonl"
    try:
        for _ in range(3000):  # up to 5 minutes for the first chunk
            if metrics.exists() and metrics.read_text().count("\n") >= 2 or first.poll() is not None:
                break
            time.sleep(0.1)
        assert first.poll() is None, first.communicate()[1][-3000:]
        code, err = train(capsys, "--run_dir", str(tmp_path), "--run_name", "twice", "--seed", "3", "--overwrite")
        assert code == 2 and "is in use by another training process" in one_sentence(err)
    finally:
        first.send_signal(signal.SIGTERM)
        _, first_err = first.communicate(timeout=300)
    assert first.returncode == 0, first_err[-3000:]
    assert {row["seed"] for row in runlog.read_metrics(str(metrics))} == {0}  # only the first process wrote


def test_a_damaged_checkpoint_is_named_and_the_previous_one_offered(run, capsys):
    state_dir = os.path.join(checkpoint.checkpoint_dir(run), "4", "state")
    files = [os.path.join(d, f) for d, _, fs in os.walk(state_dir) for f in fs]
    biggest = max(files, key=os.path.getsize)
    with open(biggest, "r+b") as f:  # one flipped bit in the middle of the arrays' data
        f.seek(os.path.getsize(biggest) // 2)
        byte = f.read(1)
        f.seek(-1, os.SEEK_CUR)
        f.write(bytes([byte[0] ^ 0x10]))
    before = snapshot(run)
    code, err = resume(capsys, run, "--total_steps", "4096")
    sentence = one_sentence(err)
    assert code == 2 and "checkpoint 4 in" in sentence and "is damaged" in sentence
    assert "the previous checkpoint is 2" in sentence
    assert snapshot(run) == before  # nothing rewritten: config.yaml and metrics.jsonl as they were
    with pytest.raises(checkpoint.CheckpointError, match="is damaged"):
        load_policy(run)


def test_a_checksum_mismatch_is_caught(run, capsys):
    """Data that still decodes but is not what was saved (here: its recorded checksum altered instead)."""
    meta_dir = os.path.join(checkpoint.checkpoint_dir(run), "4", "meta")
    path = next(os.path.join(d, f) for d, _, fs in os.walk(meta_dir) for f in fs
                if "checksums" in read(os.path.join(d, f)))
    meta = json.loads(read(path))
    name = sorted(meta["checksums"])[0]
    meta["checksums"][name] = "0" * 64
    meta[checkpoint.RECORD_CHECKSUM] = checkpoint.record_checksum(meta)  # the record itself stays consistent
    with open(path, "w") as f:
        json.dump(meta, f)
    code, err = resume(capsys, run, "--total_steps", "4096")
    assert code == 2 and f"array {name} does not match its checksum" in one_sentence(err)


def test_a_checkpoint_of_another_training_state_is_refused_in_one_sentence(run, capsys, monkeypatch):
    """A checkpoint whose arrays are not those this version trains is named, not misread: here the optimiser's
    moments kept per parameter array, against the flat vector the saved run trained with."""
    import optax

    from ppn_jax import trainer

    monkeypatch.setattr(trainer, "make_optimizer", lambda clip, rate: optax.chain(
        optax.clip_by_global_norm(clip), optax.scale_by_adam(eps=1e-5), optax.scale_by_learning_rate(rate)))
    before = snapshot(run)
    code, err = resume(capsys, run, "--total_steps", "4096")
    assert code == 2 and "holds another training state than this version of ppn_jax trains" in one_sentence(err)
    assert snapshot(run) == before


def test_a_resume_cannot_shorten_or_repeat_a_finished_run(run, capsys):
    before = snapshot(run)
    code, err = resume(capsys, run, "--total_steps", "1024")
    assert code == 2 and "a resume cannot shorten a run" in one_sentence(err)
    code, err = resume(capsys, run)
    assert code == 2 and "has finished its 4 iterations" in one_sentence(err)
    assert snapshot(run) == before  # summary.json keeps its real times and step rate


@pytest.mark.parametrize(("args", "message"), [
    (["--clip_eps", "1.5"], "clip_eps=1.5 is not accepted; it must lie in (0, 1)"),
    (["--learning_rate", "inf"], "learning_rate=inf is not accepted; it must be a finite number"),
    (["--learning_rate", "-1e-3"], "learning_rate=-0.001 is not accepted; it must be greater than 0"),
    (["--total_steps", "3e9"], "total_steps=3000000000 is not accepted; a run takes at most 2,147,483,647"),
    (["--run_name", "../../escaped"], "run_name='../../escaped' is not accepted; it must be a plain directory name"),
    (["--num_devices", "5"], "num_devices=5 is not accepted; jax.devices() lists only 1"),
])
def test_values_that_would_fail_later_are_refused_first(tmp_path, capsys, args, message):
    code, err = train(capsys, "--run_dir", str(tmp_path / "runs"), *args)
    assert code == 2 and message in one_sentence(err)
    assert not os.path.exists(tmp_path / "runs")  # nothing created


def test_negative_numbers_in_any_notation_are_values():
    config = cli.parse(["--init_log_std", "-5e-1", "--alpha_h=1e-2"]).config
    assert config.init_log_std == -0.5 and config.alpha_h == 0.01


def test_a_run_directory_that_is_a_file_is_refused(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    code, err = train(capsys, "--run_dir", str(tmp_path), "--run_name", "file")
    assert code == 2 and "is a file, not a directory" in one_sentence(err)
    code, err = train(capsys, "--run_dir", str(blocker), "--run_name", "x")
    assert code == 2 and "a path component is a file" in one_sentence(err)
    assert blocker.read_text() == "not a folder"


@contextlib.contextmanager
def mounted(kind, target, *options):
    """A tmpfs or a read-only bind mount at target, or a skip where this machine does not allow mounting."""
    os.makedirs(target, exist_ok=True)
    if kind == "tmpfs":
        argv = ["mount", "-t", "tmpfs", "-o", ",".join(options), "tmpfs", target]
    else:
        argv = ["mount", "--bind", options[0], target]
    if shutil.which("mount") is None or subprocess.run(argv, capture_output=True).returncode != 0:
        pytest.skip("mounting needs root with CAP_SYS_ADMIN, which this machine does not give")
    try:
        if kind == "bind" and subprocess.run(["mount", "-o", "remount,bind,ro", target],
                                             capture_output=True).returncode != 0:
            pytest.skip("this machine does not allow a read-only remount")
        yield target
    finally:
        subprocess.run(["umount", "-l", target], capture_output=True)


def test_a_read_only_run_directory_is_refused_before_anything_runs(run, tmp_path, capsys):
    with mounted("bind", str(tmp_path / "ro"), os.path.dirname(run)) as ro:
        ro_run = os.path.join(ro, os.path.basename(run))
        before = snapshot(ro_run)
        code, err = resume(capsys, ro_run, "--total_steps", "4096")
        assert code == 2 and "permission denied or read-only" in one_sentence(err)
        code, err = train(capsys, "--run_dir", ro, "--run_name", "new")
        assert code == 2 and "the file system is read-only" in one_sentence(err)
        code = evaluate.main([ro_run, "--episodes", "1"])
        assert code == 2 and "cannot write the evaluation into" in one_sentence(capsys.readouterr().err)
        assert snapshot(ro_run) == before


@pytest.mark.full  # training subprocesses
def test_a_full_disk_during_training_is_one_sentence_naming_the_last_good_checkpoint(tmp_path):
    with mounted("tmpfs", str(tmp_path / "small"), "size=1m") as small:
        result = subprocess.run(
            [sys.executable, os.path.join(ROOT, "train.py"), *TOY, "--total_steps", str(512 * 400),
             "--checkpoint_every", "10", "--iterations_per_chunk", "10", "--run_dir", small, "--run_name", "full"],
            capture_output=True, text=True, cwd=ROOT, timeout=600)
        assert result.returncode == 1, result.stderr[-3000:]
        sentence = one_sentence(result.stderr)
        assert "no space left on the device" in sentence and "Last good checkpoint" in sentence
        assert len(result.stderr.splitlines()) < 20, result.stderr[-3000:]  # no orbax or asyncio tracebacks
        kept = checkpoint.saved_iterations(os.path.join(small, "full"))
        assert kept and f"iteration {kept[-1]}" in sentence
        assert "?:" not in sentence  # the refused file is named
        assert not [name for _, _, files in os.walk(small) for name in files if name.endswith(".tmp")]


def test_evaluation_refuses_plans_the_run_cannot_make(run, capsys):
    for args, message in ((["--mode", "trajectory", "--depth", "3"], "the run trained its policy on predicted states "
                           "to depth d_pi=2"),
                          (["--mode", "repeat", "--depth", "1000"], "it must be at most the episode length, 100"),
                          (["--depth", "2"], "--depth has no effect with --mode mpc")):
        assert evaluate.main([run, "--episodes", "1", *args]) == 2
        assert message in one_sentence(capsys.readouterr().err)


def test_load_policy_trusts_the_checkpoint_not_config_yaml(run):
    with pytest.raises(ConfigError, match=r"seed 1 is not in .*; it has seeds \[0\]"):
        load_policy(run, seed=1)
    path = os.path.join(run, "config.yaml")
    saved = yaml.safe_load(read(path))
    for field, value in (("seeds", 2), ("task", "inverted_pendulum")):
        with open(path, "w") as f:
            yaml.safe_dump({**saved, field: value}, f)
        with pytest.raises(checkpoint.CheckpointError, match=f"config.yaml says {field}=.*holds parts of two runs"):
            load_policy(run)


def test_a_sweep_refuses_to_resume_a_run_under_an_edited_spec(tmp_path):
    spec = {"name": "edit", "results": str(tmp_path / "results"), "runs_dir": str(tmp_path / "runs"),
            "common": {"task": "toy_balance", "total_steps": 512 * 8, "num_envs": 16, "num_minibatches": 4,
                       "episode_length": 100, "iterations_per_chunk": 2, "checkpoint_every": 2},
            "runs": [{"algo": "ppo2"}]}
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    assert sweep.main([str(path), "--minutes", "0.001"]) == 0  # stops after its first chunk, with a checkpoint
    run_dir = tmp_path / "runs" / "edit" / "toy_balance_ppo2"
    assert checkpoint.saved_iterations(str(run_dir)) == [2]
    before = snapshot(run_dir)
    for change in ({"learning_rate": 1e-3}, {"num_minibatches": 8}):
        path.write_text(yaml.safe_dump({**spec, "common": {**spec["common"], **change}}))
        name, value = next(iter(change.items()))
        with pytest.raises(ConfigError, match=f"{name}={value!r} differs from .* a resumed run may change only"):
            sweep.run_sweep(*specs.load_spec(str(path)))
    assert snapshot(run_dir) == before


@pytest.mark.parametrize(("text", "message"), [
    ("- {task: toy_balance}\n", "must be a mapping of keys"),
    ("common: [seeds, 2]\nruns: [{task: toy_balance}]\n", "common must be a mapping of field: value, not list"),
    ("tasks: toy_balance\nvariants: [{algo: ppo2}]\n", "tasks must be a list of task names, not str 'toy_balance'"),
    ("tasks: [toy_balance]\nvariants: [ppo2]\n", "every entry of variants must be a mapping of field: value"),
    ("runs: [{task: toy_balance}]\nablation: {episodes: abc}\n", "has an ablation it cannot run"),
    ("runs: [{task: toy_balance, clip_eps: 2}]\n", "run {'task': 'toy_balance', 'clip_eps': 2}: clip_eps=2.0 is not"),
])
def test_malformed_sweep_specs_get_one_sentence(tmp_path, capsys, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert sweep.main([str(path)]) == 2
    assert message in one_sentence(capsys.readouterr().err)


def test_every_json_we_write_is_strict(tmp_path):
    path = str(tmp_path / "x.json")
    runlog.write_json(path, {"a": float("nan"), "b": [1.0, float("inf")], "c": {"d": -float("inf")}})
    assert json.loads(read(path), parse_constant=lambda c: pytest.fail(c)) == {
        "a": None, "b": [1.0, None], "c": {"d": None}}


@pytest.mark.full  # training subprocesses
def test_default_run_names_are_unique_when_runs_start_together(tmp_path):
    """Runs started in the same second without --run_name each claim a directory of their own (the second gets
    NAME-2, ...), by one mkdir each; none is refused as in use."""
    import threading

    base = str(tmp_path / "runs" / "toy_balance_ppn_20261222-120000")
    locks, errors = [], []

    def claim():
        try:
            locks.append(rundir.claim_unique(base))
        except rundir.RunDirError as e:
            errors.append(e)

    threads = [threading.Thread(target=claim) for _ in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not errors
    assert sorted(lock.path for lock in locks) == sorted([base] + [f"{base}-{k}" for k in range(2, 9)])

    procs = [subprocess.Popen([sys.executable, os.path.join(ROOT, "train.py"), *TOY, "--run_dir",
                               str(tmp_path / "cli"), "--eval_episodes", "0"], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, cwd=ROOT) for _ in range(3)]
    outputs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0, 0], [err[-500:] for _, err in outputs]
    run_dirs = {json.loads(out.strip().splitlines()[-1])["run_dir"] for out, _ in outputs}
    assert len(run_dirs) == 3


def test_a_second_python_run_into_a_directory_is_told_the_python_arguments(tmp_path):
    from ppn_jax import load_yaml, train_run

    config = load_yaml(os.path.join(ROOT, "configs/toy_balance_ppn_d2.yaml")).replace(
        total_steps=1024, iterations_per_chunk=2, checkpoint_every=2, progress=False, eval_episodes=0,
        run_dir=str(tmp_path), run_name="once")
    train_run(config)
    with pytest.raises(rundir.RunDirError) as refused:
        train_run(config)
    message = str(refused.value)
    assert f"resume_dir={str(tmp_path / 'once')!r}" in message and "overwrite=True" in message


def _rows(run_dir):
    return [{k: v for k, v in row.items() if k != "wall_s"}
            for row in runlog.read_metrics(os.path.join(run_dir, "metrics.jsonl"))]


def test_a_torn_last_metrics_line_is_repaired_on_resume_and_no_row_is_lost(base, run, capsys):
    """Killed while writing iteration 4's row, after checkpoint 2: the resume warns, naming the line, drops the
    torn bytes, trains iterations 3-4 again and leaves every (iteration, seed) row once, as the whole run has."""
    shutil.rmtree(os.path.join(checkpoint.checkpoint_dir(run), "4"))
    path = os.path.join(run, "metrics.jsonl")
    text = read(path)
    lines = text.splitlines()
    with open(path, "w") as f:
        f.write("\n".join(lines[:-1]) + "\n" + lines[-1][: len(lines[-1]) // 2])  # no newline: torn
    code, err = resume(capsys, run)
    assert code == 0, err[-3000:]
    assert f"warning: {path}: line {len(lines)} is incomplete (a write cut short); it is dropped" in err
    assert [(r["iteration"], r["seed"]) for r in _rows(run)] == [(r["iteration"], r["seed"]) for r in _rows(base)]
    assert read(path).endswith("\n")


def test_a_damaged_metrics_line_before_the_last_is_an_error_naming_it(run, capsys):
    path = os.path.join(run, "metrics.jsonl")
    lines = read(path).splitlines()
    lines[1] = lines[1][:10]
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    before = snapshot(run)
    code, err = resume(capsys, run, "--total_steps", "4096")
    assert code == 2, err[-3000:]
    assert f"{path}: line 2 is not a JSON row" in err and "Traceback" not in err
    assert snapshot(run) == before


def test_a_checkpoint_rotated_away_while_it_is_read_is_replaced_not_damaged(run, monkeypatch):
    """A run still training with keep_checkpoints 1 deletes its newest checkpoint as it saves the next one: an
    evaluation reading it then reads the one that is newest now, and an explicit iteration is reported as
    replaced, never as damaged."""
    from ppn_jax import policy

    original = checkpoint.read_meta
    rotated = []

    def rotate_then_read(run_dir, iteration):
        if not rotated:  # the trainer's rotation lands between listing the checkpoints and reading one
            rotated.append(iteration)
            shutil.rmtree(os.path.join(checkpoint.checkpoint_dir(run_dir), str(iteration)))
        return original(run_dir, iteration)

    monkeypatch.setattr(checkpoint, "read_meta", rotate_then_read)
    agents = policy.load_agents(run)
    assert rotated == [4] and agents.iteration == 2
    shutil.copytree(run, run + "-again")
    rotated.clear()
    with pytest.raises(checkpoint.CheckpointReplaced, match="checkpoint 2 in .* was replaced by a newer one while "
                       "it was read"):
        policy.load_agents(run + "-again", 2)


def test_a_run_too_short_for_its_time_limit_says_so_once_and_logs_the_returns_in_progress(tmp_path, capsys):
    code, err = train(capsys, "--run_dir", str(tmp_path), "--run_name", "short", "--episode_length", "1000",
                      "--eval_episodes", "0")
    assert code == 0, err[-3000:]
    assert err.count("warning: each env takes 128 steps in this run, fewer than the 1000-step time limit") == 1
    rows = runlog.read_metrics(str(tmp_path / "short" / "metrics.jsonl"))
    assert all(row["return_in_progress"] is not None for row in rows)


def test_out_of_memory_is_one_sentence_and_leaves_no_half_made_run(tmp_path, capsys, monkeypatch):
    """XLA's RESOURCE_EXHAUSTED at the first chunk (a --num_envs too large for the device): one sentence, exit 1,
    and the new run's directory removed, so the same command (or a smaller one) can simply run again."""
    import jax

    from ppn_jax import parallel

    compile_chunk = parallel.compile_chunk

    def exhausted(*args, **kwargs):
        compiled = compile_chunk(*args, **kwargs)

        def call(state):
            raise jax.errors.JaxRuntimeError("RESOURCE_EXHAUSTED: Out of memory allocating 96000000000 bytes.")

        return compiled._replace(call=call)

    monkeypatch.setattr(parallel, "compile_chunk", exhausted)
    code, err = train(capsys, "--run_dir", str(tmp_path), "--run_name", "huge")
    assert code == 1, err[-3000:]
    assert ("error: the device ran out of memory (RESOURCE_EXHAUSTED: Out of memory allocating 96000000000 bytes.); "
            "lower num_envs, unroll_length or seeds") in err and "Traceback" not in err
    assert not (tmp_path / "huge").exists()
    monkeypatch.setattr(parallel, "compile_chunk", compile_chunk)
    code, err = train(capsys, "--run_dir", str(tmp_path), "--run_name", "huge")
    assert code == 0, err[-3000:]  # the same command runs once the program fits


def test_no_folder_a_run_directory_names_becomes_the_compilation_cache(run, tmp_path, capsys, monkeypatch):
    """A crafted run directory (its config.yaml naming a cache folder of someone else's executables): neither the
    evaluation nor a resume points JAX's compilation cache there; and nothing in the package unpickles."""
    import jax

    crafted = str(tmp_path / "planted-cache")
    path = os.path.join(run, "config.yaml")
    values = yaml.safe_load(read(path))
    values["compilation_cache"] = crafted
    with open(path, "w") as f:
        yaml.safe_dump(values, f, sort_keys=False)
    monkeypatch.delenv("JAX_COMPILATION_CACHE_DIR", raising=False)
    before = jax.config.jax_compilation_cache_dir
    try:
        assert evaluate.main([run, "--episodes", "1", "--compilation_cache", "none"]) == 0
        assert jax.config.jax_compilation_cache_dir == before
        config = rundir.resume_config(run, {})
        assert config.compilation_cache != crafted
    finally:
        jax.config.update("jax_compilation_cache_dir", before)
    capsys.readouterr()
    package = os.path.join(ROOT, "ppn_jax")
    for name in os.listdir(package):
        if name.endswith(".py"):
            assert "pickle" not in read(os.path.join(package, name)), name
