"""One run over two processes (two forced CPU devices each, gloo collectives on loopback): the same per-seed
results as one process, checkpoints that move between process counts, one writer, and no hang when a peer dies."""

import os
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from ppn_jax import checkpoint, runlog
from ppn_jax.launch import free_port

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RUN = ["--task", "toy_balance", "--num_envs", "8", "--num_minibatches", "4", "--episode_length", "100",
       "--total_steps", str(8 * 32 * 8), "--seeds", "4", "--iterations_per_chunk", "1", "--checkpoint_every", "2",
       "--eval_episodes", "2", "--progress", "false"]


def cpu_env(*xla_flags):
    """The environment with XLA_FLAGS added to (the test session's compiler flags stay)."""
    return {**os.environ, "XLA_FLAGS": " ".join((os.environ.get("XLA_FLAGS", ""), *xla_flags)), "JAX_PLATFORMS": "cpu"}


def one_process(*args):
    return subprocess.Popen([sys.executable, "train.py", *args], cwd=ROOT,
                            env=cpu_env("--xla_force_host_platform_device_count=4"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def launched(*args, xla_flags=()):
    return subprocess.Popen([sys.executable, "-m", "ppn_jax.launch", "--processes", "2", "--devices_per_process", "2",
                             "--", "train.py", *args], cwd=ROOT, env=cpu_env(*xla_flags),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def finish(proc, timeout=300):
    out, err = proc.communicate(timeout=timeout)
    assert proc.returncode == 0, err[-3000:]
    return out, err


def wait_for_rows(run_dir, rows=4):
    """Until the run has written `rows` metric rows (it is training)."""
    metrics = pathlib.Path(run_dir, "metrics.jsonl")
    deadline = time.time() + 300
    while not (metrics.exists() and metrics.read_text().count("\n") >= rows) and time.time() < deadline:
        time.sleep(0.05)


def cut_after_first_rows(proc, run_dir):
    """SIGTERM once the run has written metrics; it saves a checkpoint and exits 0."""
    wait_for_rows(run_dir)
    proc.send_signal(signal.SIGTERM)
    _, err = finish(proc)
    assert not os.path.exists(os.path.join(run_dir, "summary.json")), err[-2000:]  # really interrupted
    saved = checkpoint.saved_iterations(run_dir)
    assert saved, f"no checkpoint in {os.listdir(run_dir)}: {err[-2000:]}"
    return saved[-1]


def returns(run_dir):
    rows = runlog.read_metrics(os.path.join(run_dir, "metrics.jsonl"))
    return [(r["iteration"], r["seed"], r["episode_return"], r["loss"]) for r in rows]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted one-process run (seeds over four devices: each seed's one-device result)."""
    folder = tmp_path_factory.mktemp("reference")
    finish(one_process(*RUN, "--run_dir", str(folder), "--run_name", "ref"))
    return str(folder / "ref")


def test_two_processes_match_one_write_once_and_resume_in_one(reference, tmp_path):
    run = str(tmp_path / "two")
    # started by hand with the command's flags, as on a cluster; process 1 with another umask, so its files show
    coordinator = f"127.0.0.1:{free_port()}"
    env = cpu_env("--xla_force_host_platform_device_count=2")
    command = [sys.executable, "train.py", *RUN, "--run_dir", str(tmp_path), "--run_name", "two",
               "--coordinator", coordinator, "--num_processes", "2", "--process_id"]
    procs = [subprocess.Popen(["sh", "-c", f'umask {umask} && exec "$@"', "sh", *command, str(i)], cwd=ROOT, env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for i, umask in ((0, "022"), (1, "077"))]
    wait_for_rows(run)
    for proc in procs:
        proc.send_signal(signal.SIGTERM)
    (_, err0), (out1, err1) = finish(procs[0]), finish(procs[1])
    assert "Resume with" in err0 and out1 == ""
    assert "[Gloo]" not in err0 + err1  # gloo's connection lines are held back
    stopped_at = checkpoint.saved_iterations(run)[-1]
    assert 0 < stopped_at < 8
    for dirpath, _, files in os.walk(run):
        if os.path.relpath(dirpath, run).split(os.sep)[0] == "checkpoints":
            continue  # orbax's multi-process save: every process writes its shards
        for name in files:
            assert os.stat(os.path.join(dirpath, name)).st_mode & 0o044, f"{name} was written by process 1"
    # the rest in one process: the run continues as the uninterrupted one
    finish(one_process("--resume", run))
    assert returns(run) == returns(reference)


def test_one_process_run_resumes_in_two(reference, tmp_path):
    run = str(tmp_path / "one")
    cut_after_first_rows(one_process(*RUN, "--run_dir", str(tmp_path), "--run_name", "one"), run)
    out, err = finish(launched("--resume", run))
    assert out.count("\n") == 1 and '"run_dir"' in out  # process 0's JSON line only
    assert returns(run) == returns(reference)


def test_envs_over_two_processes_match_within_float_rounding_and_all_reduce(reference, tmp_path):
    dump = tmp_path / "hlo"
    run = str(tmp_path / "envs")
    # stopped after a few iterations: every gradient step waits on an all-reduce between the processes
    cut_after_first_rows(launched(*RUN, "--parallel", "envs", "--run_dir", str(tmp_path), "--run_name", "envs",
                                  xla_flags=(f"--xla_dump_to={dump}", "--xla_dump_hlo_as_text")), run)
    ours = returns(run)
    theirs = returns(reference)[:len(ours)]
    assert len(ours) >= 4 and [r[:2] for r in ours] == [r[:2] for r in theirs]
    np.testing.assert_allclose([r[3] for r in ours], [r[3] for r in theirs], rtol=2e-3, atol=2e-3)
    assert any("all-reduce" in f.read_text() for f in dump.glob("*after_optimizations.txt"))


def test_a_killed_peer_ends_the_run_with_one_sentence_and_it_resumes(tmp_path):
    run = str(tmp_path / "killed")
    proc = launched(*RUN, "--run_dir", str(tmp_path), "--run_name", "killed")
    wait_for_rows(run, rows=4 * 3)  # past the checkpoint of iteration 2, five iterations before the end
    os.kill(_child_with_process_id(proc.pid, 1), signal.SIGKILL)
    killed = time.time()
    _, err = proc.communicate(timeout=120)
    assert time.time() - killed < 30 and proc.returncode == 1
    assert "error: process 1 of 2 exited with code -9; stopping the others" in err
    assert "Traceback" not in err
    finish(one_process("--resume", run))
    assert os.path.exists(os.path.join(run, "summary.json"))


def test_a_killed_peer_without_the_launcher_leaves_the_survivor_one_sentence_and_exit_1(tmp_path):
    """Processes started by hand (as on a cluster): the survivor of a killed peer says so in one sentence and exits
    with 1 at once, not with an abort of the coordination service's shutdown (134) half a minute later."""
    run = str(tmp_path / "hand")
    env = cpu_env("--xla_force_host_platform_device_count=2")
    command = [sys.executable, "train.py", *RUN, "--run_dir", str(tmp_path), "--run_name", "hand", "--coordinator",
               f"127.0.0.1:{free_port()}", "--num_processes", "2", "--process_id"]
    procs = [subprocess.Popen([*command, str(i)], cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for i in (0, 1)]
    wait_for_rows(run, rows=4 * 3)
    procs[1].kill()
    killed = time.time()
    _, err = procs[0].communicate(timeout=180)
    procs[1].communicate()
    assert procs[0].returncode == 1, err[-3000:]
    assert "lost another process of this multi-process run" in err and "Traceback" not in err
    assert time.time() - killed < 60


def _child_with_process_id(parent: int, process_id: int) -> int:
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{pid}/stat") as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
            with open(f"/proc/{pid}/environ", "rb") as f:
                env = f.read().split(b"\0")
        except OSError:
            continue
        if ppid == parent and f"JAX_PROCESS_ID={process_id}".encode() in env:
            return int(pid)
    raise AssertionError(f"no child of {parent} with JAX_PROCESS_ID={process_id}")
