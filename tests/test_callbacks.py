"""A user's callbacks through the Python API: each chunk's end reaches them with its rows and state, and one that
returns False stops the run as a signal does (a checkpoint, then RunInterrupted), after which it resumes exactly."""

import jax
import numpy as np
import pytest

from ppn_jax import Config, train_run
from ppn_jax.errors import RunInterrupted
from ppn_jax.rundir import resume_config
from ppn_jax.runlog import read_metrics

TOY = Config(task="toy_balance", num_envs=16, unroll_length=32, num_minibatches=4, episode_length=100,
             iterations_per_chunk=5, total_steps=16 * 32 * 15, eval_episodes=0, progress=False, seeds=2)


def test_callbacks_see_every_chunk_and_one_can_stop_the_run_which_then_resumes_exactly(tmp_path):
    seen = []

    def record(end):
        seen.append((end.iteration, end.env_steps, len(end.rows), {r["seed"] for r in end.rows}))
        assert jax.tree.leaves(end.state().params["net"])[0].shape[0] == 2  # the run's seeds first

    summary = train_run(TOY.replace(run_dir=str(tmp_path), run_name="whole"), callbacks=(record,))
    assert seen == [(5, 5 * 512, 10, {0, 1}), (10, 10 * 512, 10, {0, 1}), (15, 15 * 512, 10, {0, 1})]

    stopped = str(tmp_path / "stopped")
    with pytest.raises(RunInterrupted, match="stopped by a callback after iteration 10"):
        train_run(TOY.replace(run_dir=str(tmp_path), run_name="stopped"),
                  callbacks=(lambda end: end.iteration < 10,))
    resumed = train_run(resume_config(stopped, {}), stopped)
    whole = read_metrics(f"{summary['run_dir']}/metrics.jsonl")
    again = read_metrics(f"{resumed['run_dir']}/metrics.jsonl")
    assert [(r["iteration"], r["seed"], r["loss"]) for r in again] == [(r["iteration"], r["seed"], r["loss"])
                                                                      for r in whole]
    assert np.isclose(resumed["mean_return"], summary["mean_return"])
