"""Spreading a program over devices: 4 CPU devices (XLA's forced host platform count, in a subprocess) against one.

The seed-sharded program gives every seed its one-device result without any cross-device communication; the
env-sharded one matches the unsharded update within float tolerance; checkpoints move between device counts.
"""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

SCRIPT = r"""
import json, sys
import jax, numpy as np
from ppn_jax import Config, checkpoint, make_train, parallel
from ppn_jax.rundir import resume_config
from ppn_jax.program import init_args, init_program
from ppn_jax.runner import train_run

assert len(jax.devices()) == 4, jax.devices()
folder = sys.argv[1]
base = Config(task="toy_balance", num_envs=16, unroll_length=32, num_minibatches=4, episode_length=100,
              iterations_per_chunk=2, total_steps=16 * 32 * 2, checkpoint_every=0, seeds=4, progress=False,
              eval_episodes=0, run_dir=folder)
out = {}
for mode in ("none", "seeds", "envs"):
    summary = train_run(base.replace(parallel=mode, run_name=mode))
    out[mode] = summary["final_return_by_seed"]

COLLECTIVES = ("all-reduce", "all-gather", "all-to-all", "collective-permute", "reduce-scatter")
for mode in ("seeds", "envs"):
    config = base.replace(parallel=mode)
    trainer = make_train(config)
    layout = parallel.plan(config, config.seeds)
    state = parallel.place(layout, jax.jit(init_program(trainer))(*init_args([config])))
    hlo = parallel.compile_chunk(layout, jax.vmap(trainer.train_chunk), state).executable.as_text()
    out[f"{mode}_collectives"] = sorted({c for c in COLLECTIVES if c in hlo})
    out[f"{mode}_layout"] = layout.describe()

# Saved on one device, resumed on four; saved on four, resumed on one: both continue the same run.
longer = {"total_steps": 16 * 32 * 4}
for run, mode in (("none", "seeds"), ("seeds", "none")):
    summary = train_run(resume_config(f"{folder}/{run}", {**longer, "parallel": mode}), f"{folder}/{run}")
    out[f"{run}_resumed_on_{mode}"] = summary["final_return_by_seed"]
with open(sys.argv[2], "w") as f:
    json.dump(out, f)
"""


@pytest.fixture(scope="module")
def four_devices(tmp_path_factory):
    folder = tmp_path_factory.mktemp("parallel")
    out = folder / "out.json"
    env = {**os.environ, "JAX_PLATFORMS": "cpu",
           "XLA_FLAGS": f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count=4"}
    result = subprocess.run([sys.executable, "-c", SCRIPT, str(folder / "runs"), str(out)], capture_output=True,
                            text=True, cwd=ROOT, env=env, timeout=900)
    assert result.returncode == 0, result.stderr[-3000:]
    return folder / "runs", json.loads(out.read_text())


def returns(by_seed):
    return np.array([by_seed[str(k)] for k in range(4)])


def test_seed_axis_over_four_devices_gives_each_seed_its_one_device_result(four_devices):
    _, out = four_devices
    np.testing.assert_allclose(returns(out["seeds"]), returns(out["none"]), rtol=1e-4)
    assert out["seeds_collectives"] == []  # agents are independent: no device talks to another
    assert out["seeds_layout"].startswith("seeds axis split over 4 devices")


def test_env_axis_over_four_devices_matches_the_unsharded_update(four_devices):
    _, out = four_devices
    np.testing.assert_allclose(returns(out["envs"]), returns(out["none"]), rtol=1e-3)
    assert "all-reduce" in out["envs_collectives"]


def test_checkpoints_move_between_device_counts(four_devices):
    runs, out = four_devices
    np.testing.assert_allclose(returns(out["none_resumed_on_seeds"]), returns(out["seeds_resumed_on_none"]),
                               rtol=1e-3)
    from ppn_jax import load_agents

    agents = load_agents(str(runs / "none"))  # resumed on four devices and saved from them; read on one here
    assert agents.iteration == 4 and np.asarray(agents.obs_stats.mean).shape[0] == 4


def test_uneven_splits_are_refused_in_one_sentence():
    from ppn_jax import Config, parallel
    from ppn_jax.config import ConfigError

    with pytest.raises(ConfigError, match="num_devices=2 is not accepted; jax.devices\\(\\) lists only 1"):
        parallel.plan(Config(num_devices=2), 4)
    assert parallel.plan(Config(), 15).mode == "none"  # one device here: 'auto' falls back to it
