"""Traced programs kept across processes: a second compile of the same program reads its trace and computes the same,
another program or a damaged entry is traced afresh, and what JAX cannot export compiles as before."""

import json
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import struct

from ppn_jax import envs, tasks, trace_cache

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@struct.dataclass
class Carry:
    x: jax.Array
    table: tuple = struct.field(pytree_node=False)  # static data, as MJX's model arrays in its state


@pytest.fixture
def folder(tmp_path, monkeypatch):
    monkeypatch.setattr(trace_cache, "folder", lambda: str(tmp_path))
    return tmp_path


def counting(traces: list):
    def step(carry: Carry, scale):
        traces.append(1)
        return carry.replace(x=carry.x * scale + jnp.asarray(carry.table).sum()), {"mean": jnp.mean(carry.x)}
    return step


def args(table=(1.0, 2.0)):
    return Carry(jnp.arange(4.0), tuple(table)), jnp.float32(2.0)


def test_a_second_compile_reads_the_trace_and_computes_the_same(folder):
    traces = []
    first = trace_cache.compile_program(counting(traces), args(), "step v1")
    assert not first.loaded and len(traces) == 1
    again = trace_cache.compile_program(counting(traces), args(), "step v1")
    assert again.loaded and len(traces) == 1  # not traced
    assert min(first.trace_s, first.xla_s, again.trace_s, again.xla_s) > 0
    (carry, _), (carry2, metrics2) = first.call(*args()), again.call(*args())
    np.testing.assert_array_equal(carry.x, carry2.x)
    np.testing.assert_array_equal(carry.x, np.arange(4.0) * 2 + 3)
    assert isinstance(carry2, Carry) and carry2.table == (1.0, 2.0) and set(metrics2) == {"mean"}
    with pytest.raises(ValueError, match="compiled for arguments"):
        again.call(args()[0])


def test_other_names_or_other_static_data_trace_afresh(folder):
    traces = []
    trace_cache.compile_program(counting(traces), args(), "step v1")
    trace_cache.compile_program(counting(traces), args(), "step v2")
    other = trace_cache.compile_program(counting(traces), args(table=(5.0, 2.0)), "step v1")
    assert len(traces) == 3 and not other.loaded
    np.testing.assert_array_equal(other.call(*args(table=(5.0, 2.0)))[0].x, np.arange(4.0) * 2 + 7)


def test_a_damaged_entry_is_traced_again_and_replaced(folder):
    traces = []
    trace_cache.compile_program(counting(traces), args(), "step v1")
    (entry,) = folder.glob("*.program")
    entry.write_bytes(entry.read_bytes()[:100])
    damaged = trace_cache.compile_program(counting(traces), args(), "step v1")
    assert not damaged.loaded and len(traces) == 2
    np.testing.assert_array_equal(damaged.call(*args())[0].x, np.arange(4.0) * 2 + 3)
    assert trace_cache.compile_program(counting(traces), args(), "step v1").loaded


def test_what_jax_cannot_export_compiles_as_before_and_is_not_tried_again(folder):
    traces = []

    def with_callback():  # a new function each time, so that jax.jit's own cache does not hide a trace
        def fn(x):
            traces.append(1)
            return jax.pure_callback(lambda v: np.asarray(v) + 1, jax.ShapeDtypeStruct(x.shape, x.dtype), x)
        return fn

    x = jnp.arange(3.0)
    first = trace_cache.compile_program(with_callback(), (x,), "callback")
    np.testing.assert_array_equal(first.call(x), [1.0, 2.0, 3.0])
    assert list(folder.glob("*.not-exportable")) and not list(folder.glob("*.program"))
    assert len(traces) == 2  # the attempt to export, then the plain compile
    again = trace_cache.compile_program(with_callback(), (x,), "callback")
    assert len(traces) == 3 and not again.loaded  # the plain compile alone
    np.testing.assert_array_equal(again.call(x), [1.0, 2.0, 3.0])


def test_no_names_no_folder(folder):
    traces = []
    compiled = trace_cache.compile_program(counting(traces), args(), None)
    np.testing.assert_array_equal(compiled.call(*args())[0].x, np.arange(4.0) * 2 + 3)
    assert not list(folder.iterdir())


def test_sharded_donated_program_and_its_output_shape(folder):
    mesh = jax.sharding.Mesh(np.array(jax.devices()[:1]), ("devices",))
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec())
    shape = trace_cache.output_shape(counting([]), args(), "sharded", (sharding, sharding), sharding)
    assert shape[0].x.shape == (4,) and shape[0].table == (1.0, 2.0)
    compiled = trace_cache.compile_program(counting([]), args(), "sharded", (sharding, sharding), donate=True,
                                           out_shardings=sharding)
    assert compiled.loaded  # the trace output_shape kept
    carry, _ = compiled.call(*args())
    assert carry.x.sharding == sharding
    np.testing.assert_array_equal(carry.x, np.arange(4.0) * 2 + 3)


def test_the_observation_size_is_read_from_the_kept_reset(folder):
    toy, resets = tasks.make_env("toy_balance"), []

    class CountingResets:  # toy_balance, counting the traces of its reset
        action_size = toy.action_size
        step = staticmethod(toy.step)

        def reset(self, key):
            resets.append(1)
            return toy.reset(key)

    env = CountingResets()
    size = envs.observation_size(env, "toy_balance")
    assert size == toy.reset(jax.random.PRNGKey(0)).obs.shape[-1] and len(resets) == 1
    assert envs.observation_size(env, "toy_balance") == size and len(resets) == 1  # read, not traced
    assert envs.observation_size(env) == size and len(resets) == 2  # nothing describes the env: traced


def test_a_second_training_command_reads_its_traces_and_trains_and_evaluates_the_same(tmp_path):
    env = {**os.environ, "JAX_COMPILATION_CACHE_DIR": str(tmp_path / "cache")}
    kept = tmp_path / "cache" / trace_cache.FOLDER_NAME
    summaries, logs, programs = [], [], []
    for name in ("first", "second"):
        result = subprocess.run(
            [sys.executable, os.path.join(ROOT, "train.py"), "--task", "toy_balance", "--num_envs", "8",
             "--total_steps", "512", "--iterations_per_chunk", "2", "--eval_episodes", "2", "--progress", "false",
             "--run_dir", str(tmp_path / "runs"), "--run_name", name],
            capture_output=True, text=True, timeout=600, cwd=ROOT, env=env)
        assert result.returncode == 0, result.stderr[-3000:]
        summaries.append(json.loads(result.stdout))
        logs.append(result.stderr)
        programs.append(sorted(os.listdir(kept)))
    assert "trace kept" not in logs[0] and "(its trace kept from an earlier start;" in logs[1]
    # the observation size's reset, init, chunk and the final evaluation, each kept by the first command and read,
    # not added to, by the second
    assert len(programs[0]) == 4 and all(p.endswith(".program") for p in programs[0]) and programs[1] == programs[0]
    assert summaries[0]["mean_return"] == summaries[1]["mean_return"]
    assert summaries[0]["eval_mean_return"] == summaries[1]["eval_mean_return"]
    first, second = ((tmp_path / "runs" / n / "metrics.jsonl").read_text().splitlines() for n in ("first", "second"))
    strip = [{k: v for k, v in json.loads(row).items() if not k.endswith("_s") and k != "time"} for row in first]
    assert strip == [{k: v for k, v in json.loads(row).items() if not k.endswith("_s") and k != "time"}
                     for row in second]
