"""The command end to end on a real MJX task: compiles, steps, and writes a complete run directory."""

import json
import os
import subprocess
import sys

import pytest
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def pendulum_run(tmp_path_factory):
    """A short 2-seed inverted-pendulum PPN d=2 run through the command (one MJX compile, shared by the tests below;
    the smallest brax task, so the compile stays short on a CPU)."""
    folder = tmp_path_factory.mktemp("command")
    result = subprocess.run(
        [sys.executable, os.path.join(ROOT, "train.py"),
         "--config", os.path.join(ROOT, "configs/inverted_pendulum_ppn_d2.yaml"),
         "--total_steps", "4096", "--iterations_per_chunk", "1", "--num_envs", "16", "--num_minibatches", "4",
         "--seeds", "2", "--seed", "5", "--episode_length", "100", "--run_dir", str(folder), "--run_name", "run",
         "--tensorboard", "true"],
        capture_output=True, text=True, timeout=900, cwd=ROOT,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    return folder / "run"


def scalar_tags(folder):
    """The scalar tags in a folder's TensorBoard event files (TFRecord framing: length, its CRC, data, its CRC)."""
    import struct

    from tensorboardX.proto import event_pb2

    tags = set()
    for name in os.listdir(folder):
        with open(folder / name, "rb") as f:
            while header := f.read(12):
                (length,) = struct.unpack("<Q", header[:8])
                event = event_pb2.Event.FromString(f.read(length))
                f.read(4)
                tags |= {value.tag for value in event.summary.value}
    return tags


def test_train_command_writes_the_run_directory(pendulum_run):
    run = pendulum_run
    config = yaml.safe_load((run / "config.yaml").read_text())
    assert config["task"] == "inverted_pendulum" and config["depth"] == 2 and config["seeds"] == 2
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert [(r["iteration"], r["seed"]) for r in rows] == [(i, s) for i in range(1, 9) for s in (5, 6)]
    for row in rows:
        assert len(row["policy_loss"]) == 3 and all(v is not None for v in row["value_loss"])
        assert 0.0 <= row["masked_frac"][2] <= 1.0 and row["env_steps"] == 512 * row["iteration"]
    assert any(r["episode_return"] is not None for r in rows)  # the pole falls early under a random policy
    summary = json.loads((run / "summary.json").read_text())
    assert set(summary["final_return_by_seed"]) == {"5", "6"} and summary["env_steps"] == 4096
    parts = summary["compile_parts_s"]  # where the start's time went: set-up, the chunk's trace, XLA's compile
    assert min(parts.values()) >= 0 and abs(sum(parts.values()) - summary["compile_s"]) < 0.05
    assert parts["init"] > 0 and parts["xla"] > 0  # the fresh start compiled its init program, then training's
    assert any(name.startswith("events") for name in os.listdir(run / "tensorboard"))
    assert {"loss/mean", "loss/std", "loss/min", "loss/max"} <= scalar_tags(run / "tensorboard")  # all seeds
    assert (run / "learning_curve.png").exists() and "eval_mean_return" in summary
    assert summary["device_kind"] == "cpu" and {"ppn_jax", "jax", "mujoco-mjx", "brax"} <= set(summary["versions"])


def test_evaluate_with_render_writes_html_and_mp4(pendulum_run):
    """The evaluation command with --render on that run (MuJoCo renders through EGL); deterministic, 10 episodes, as
    the run's own final evaluation."""
    run = pendulum_run
    result = subprocess.run([sys.executable, "-m", "ppn_jax.evaluate", str(run), "--deterministic", "--render"],
                            capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "fork" not in result.stderr  # JAX's fork warning at imageio's ffmpeg start is held back
    report = json.loads((run / "eval_mpc_d2_deterministic.json").read_text())
    assert report["task"] == "inverted_pendulum"
    assert {k: len(v) for k, v in report["returns_by_seed"].items()} == {"5": 10, "6": 10}
    for seed in (5, 6):
        html = (run / f"episode_seed{seed}.html").read_text()
        assert "<html" in html.lower() and "new Viewer(" in html and len(html) > 5_000  # the viewer and its system
        mp4 = run / f"episode_seed{seed}.mp4"
        assert mp4.exists(), result.stderr[-2000:]
        assert mp4.read_bytes()[4:8] == b"ftyp"  # an MP4 container


def test_the_tensorboard_hint_says_how_to_get_the_viewer_where_it_is_missing(monkeypatch):
    import shutil

    from ppn_jax import Config, cli

    summary = {"run_dir": "runs/r", "mean_return": 1.0, "std_return": 0.0}
    config = Config(tensorboard=True)
    monkeypatch.setattr(shutil, "which", lambda name: None)
    assert "tensorboard --logdir runs/r/tensorboard   # the viewer: pip install 'ppn_jax[tensorboard]'" in \
        cli.closing_lines(config, summary)
    monkeypatch.setattr(shutil, "which", lambda name: "/usr/bin/" + name)
    assert cli.closing_lines(config, summary).endswith("tensorboard --logdir runs/r/tensorboard")


def test_the_train_further_hint_doubles_the_steps_the_run_trained_not_the_ones_asked_for():
    from ppn_jax import Config, cli

    config = Config(task="toy_balance", total_steps=8192, num_envs=64, unroll_length=32, iterations_per_chunk=10)
    assert config.num_iterations * config.batch_size == 20480  # rounded up to one whole chunk
    hint = cli.closing_lines(config, {"run_dir": "runs/r", "mean_return": 1.0, "std_return": 0.0})
    assert "python train.py --resume runs/r --total_steps 40960" in hint  # longer than the run, so it is taken


COMPILE_AHEAD = """
import os, sys
from ppn_jax.config import Config
from ppn_jax.runner import compile_ahead, train_runs
cache = os.environ["JAX_COMPILATION_CACHE_DIR"]
base = Config(task="toy_balance", num_envs=16, num_minibatches=4, total_steps=1024, iterations_per_chunk=2, seeds=2,
              eval_episodes=0, progress=False, run_dir=sys.argv[1])
runs = [base.replace(algo="ppo2", run_name="ppo2"), base.replace(algo="ppn", depth=2, run_name="ppn")]
compile_ahead(runs)
ahead = set(os.listdir(cache))
train_runs(runs)
print(len(ahead), len(set(os.listdir(cache)) - ahead))
"""


def test_programs_compiled_ahead_are_what_the_start_reads_from_the_compilation_cache(tmp_path):
    """A sweep compiles its next program while one trains: `compile_ahead` must put the init program and the
    training chunk in JAX's persistent cache under the very keys the runs' start looks up, so that the start
    compiles nothing new (a fresh process: the cache folder is chosen once per process)."""
    environment = {**os.environ, "JAX_COMPILATION_CACHE_DIR": str(tmp_path / "cache")}
    result = subprocess.run([sys.executable, "-c", COMPILE_AHEAD, str(tmp_path / "runs")], capture_output=True,
                            text=True, timeout=900, cwd=ROOT, env=environment)
    assert result.returncode == 0, result.stderr[-3000:]
    ahead, added = map(int, result.stdout.split()[-2:])
    assert ahead >= 1 and added == 0, result.stdout
