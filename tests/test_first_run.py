"""What a new user meets first: a quiet console (stdout is the final JSON line), a hint when a GPU goes unused,
the rounding of total_steps said, and the installed entry points."""

import json
import os
import subprocess
import sys

import pytest

from ppn_jax import Config, parallel, quiet, train_run

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TOY = ["--config", os.path.join(ROOT, "configs/toy_balance_ppn_d2.yaml"), "--total_steps", "1000",
       "--iterations_per_chunk", "2", "--progress", "false"]


def test_a_run_prints_one_json_line_on_stdout_and_no_third_party_noise(tmp_path):
    result = subprocess.run([sys.executable, os.path.join(ROOT, "train.py"), *TOY, "--run_dir", str(tmp_path),
                             "--run_name", "quiet"], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    (line,) = result.stdout.splitlines()  # `python train.py ... | jq` works
    summary = json.loads(line)
    assert summary["run_dir"] == str(tmp_path / "quiet")
    assert summary["eval_mean_return"] is not None  # a deterministic evaluation by default, beside the training return
    assert "evaluation return" in result.stderr and f"python -m ppn_jax.evaluate {tmp_path / 'quiet'}" in result.stderr
    with open(tmp_path / "quiet" / "learning_curve.png", "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    for noise in (*quiet.MJX_IMPORT_LINES, "not actively being maintained", "WARNING:absl"):
        assert noise not in result.stdout + result.stderr
    # 1000 steps are 2 iterations of 16 envs x 32 steps: said, with the whole-chunk rule.
    assert "total_steps=1000 rounded up to 1,024 env steps per agent" in result.stderr
    assert "compiling the training program" in result.stderr and "compiled in" in result.stderr
    script = f"from ppn_jax import load_policy; load_policy({str(tmp_path / 'quiet')!r})"
    load = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert load.returncode == 0 and load.stdout == "" and "absl" not in load.stderr, load.stderr[-2000:]


def test_progress_says_the_time_left_at_this_command_s_pace(capsys, monkeypatch):
    from ppn_jax import runlog

    assert [runlog.duration(s) for s in (0.4, 42, 187, 3900)] == ["0s", "42s", "3m07s", "1h05m"]
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False)
    # A resumed run began at step 200: 400 steps in 10 s leave 400 more, 10 s.
    progress = runlog.Progress(total_steps=1000, enabled=True, start_steps=200)
    progress.update(600, sps=40.0, recent_return=12.5, elapsed=10.0)
    progress.update(1000, sps=40.0, recent_return=None, elapsed=20.0)
    progress.update(1000, sps=40.0, recent_return=None, elapsed=20.0, in_progress=321.5)
    first, last, running = capsys.readouterr().err.splitlines()  # a plain line per chunk where stderr is no terminal
    assert "600/1,000" in first and "return     12.50" in first and first.endswith("10s | ETA    10s")
    assert "0.0K steps/s" in first  # per agent, as the steps are
    assert "return    n/a" in last and last.endswith("20s | ETA     0s")
    assert "return    321.50 (episodes in progress)" in running  # long episodes: the return so far, labelled
    runlog.Progress(total_steps=1000, enabled=False).update(600, 40.0, 1.0, 10.0)
    assert capsys.readouterr().err == ""


def test_other_lines_printed_during_the_mjx_import_pass_through(capsys):
    with quiet.mjx_import():
        print("Failed to import warp: No module named 'warp'")
        print("something else")
    assert capsys.readouterr().out == "something else\n"


def test_a_visible_gpu_unused_by_jax_gets_a_hint(tmp_path, monkeypatch):
    fake = tmp_path / "nvidia-smi"
    fake.write_text("#!/bin/sh\n")
    fake.chmod(0o755)
    monkeypatch.setenv("PATH", f"{tmp_path}:{os.environ['PATH']}")
    hint = parallel.gpu_unused()  # this machine's JAX runs on the CPU
    assert hint is not None and "pip install -e '.[cuda12]'" in hint and "'.[cuda13]'" in hint


@pytest.mark.parametrize("argv", [[sys.executable, "-m", "ppn_jax", "--help"],
                                  [os.path.join(os.path.dirname(sys.executable), "ppn-train"), "--help"]],
                         ids=["python -m ppn_jax", "ppn-train"])
def test_the_training_command_is_installed(argv):
    if not os.path.exists(argv[0]):
        pytest.skip("the package is not installed with its console scripts in this environment")
    result = subprocess.run(argv, capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert result.returncode == 0 and "--task NAME" in result.stdout and "--list_tasks" in result.stdout


def test_the_persistent_compilation_cache_is_on_by_default(tmp_path, monkeypatch):
    import jax

    from ppn_jax import Config
    from ppn_jax.compiling import use_compilation_cache

    assert Config().compilation_cache == "~/.cache/ppn_jax/xla"
    before = jax.config.jax_compilation_cache_dir
    try:
        monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", "/elsewhere")  # the environment's choice wins
        use_compilation_cache(str(tmp_path))
        assert jax.config.jax_compilation_cache_dir == before
        monkeypatch.delenv("JAX_COMPILATION_CACHE_DIR")
        use_compilation_cache(str(tmp_path))
        assert jax.config.jax_compilation_cache_dir == str(tmp_path)
    finally:
        jax.config.update("jax_compilation_cache_dir", before)


@pytest.mark.full  # wandb's offline writer starts a process of its own
def test_wandb_offline_logs_statistics_over_seeds(tmp_path, monkeypatch):
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_SILENT", "true")
    config = Config(task="toy_balance", num_envs=16, num_minibatches=4, episode_length=100, total_steps=16 * 32 * 4,
                    seeds=2, run_dir=str(tmp_path), run_name="wb", eval_episodes=0, progress=False, wandb="ppn-test")
    summary = train_run(config)
    runs = [d for d in os.listdir(os.path.join(summary["run_dir"], "wandb")) if d.startswith("offline-run-")]
    assert len(runs) == 1
    (run_file,) = [n for n in os.listdir(os.path.join(summary["run_dir"], "wandb", runs[0])) if n.endswith(".wandb")]
    with open(os.path.join(summary["run_dir"], "metrics.jsonl")) as f:
        assert len([json.loads(line) for line in f]) == 2 * config.num_iterations
    with open(os.path.join(summary["run_dir"], "wandb", runs[0], run_file), "rb") as f:
        assert b"episode_return/mean" in f.read()
