"""Running a training job on the host: compile once, loop over chunks, log, checkpoint, stop cleanly, resume.

Exit conditions of `train_run`: it finishes (final checkpoint and summary.json written), it is interrupted by
Ctrl-C or SIGTERM (the current chunk finishes, a checkpoint is saved, `RunInterrupted` is raised), or a loss or a
parameter becomes non-finite (nothing is saved, the last good checkpoint stays, `NonFiniteError` is raised).
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time

import jax
import numpy as np

from ppn_jax import checkpoint, runlog
from ppn_jax.config import Config, ConfigError, load_yaml, save_yaml
from ppn_jax.trainer import Trainer, make_train

# Fields a resumed run may change: none of them changes the compiled shapes or the algorithm.
RESUMABLE_FIELDS = ("total_steps", "progress", "tensorboard", "eval_episodes", "checkpoint_every",
                    "keep_checkpoints")


class RunInterrupted(Exception):
    """Stopped by a signal after saving a checkpoint; the message says how to resume."""


class NonFiniteError(Exception):
    """A loss or a parameter became NaN or infinite."""


class _StopOnSignal:
    """Turns SIGINT and SIGTERM into a flag that the chunk loop reads between chunks."""

    def __init__(self):
        self.signal_name: str | None = None

    def __enter__(self):
        self._previous = {s: signal.signal(s, self._handle) for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def _handle(self, signum, _frame):
        self.signal_name = signal.Signals(signum).name
        print(f"\n{self.signal_name} received: finishing the current chunk, then saving.", file=sys.stderr)

    def __exit__(self, *exc):
        for s, handler in self._previous.items():
            signal.signal(s, handler)


def resume_config(run_dir: str, overrides: dict) -> Config:
    """The config of an existing run with the allowed overrides; ConfigError for anything else."""
    if not os.path.isdir(run_dir):
        raise ConfigError(f"run directory {run_dir} does not exist.")
    path = os.path.join(run_dir, "config.yaml")
    if not os.path.exists(path):
        raise ConfigError(f"{run_dir} is not a run directory: it has no config.yaml.")
    config = load_yaml(path)
    refused = sorted(set(overrides) - set(RESUMABLE_FIELDS))
    if refused:
        raise ConfigError(
            f"{refused[0]} cannot be changed when resuming (it would change the compiled program or the "
            f"algorithm); a resume accepts only {', '.join(RESUMABLE_FIELDS)}."
        )
    return config.replace(**overrides)


def _seed_keys(config: Config):
    return jax.vmap(jax.random.PRNGKey)(np.arange(config.seed, config.seed + config.seeds))


def _restore(trainer: Trainer, run_dir: str):
    """(state, iteration) of a run's newest checkpoint, after checking it belongs to this task and size."""
    config = trainer.config
    iteration = checkpoint.latest_iteration(run_dir)
    meta = checkpoint.read_meta(run_dir, iteration)
    checkpoint.check_compatible(meta, config, trainer.env.observation_size, trainer.env.action_size, run_dir)
    abstract = jax.eval_shape(jax.vmap(trainer.init), _seed_keys(config))
    return checkpoint.restore_state(run_dir, iteration, abstract), iteration


def train_run(config: Config, resume_dir: str | None = None, deadline: float | None = None) -> dict:
    """Train `config.seeds` agents (vmapped), chunk by chunk, into a new run directory or a resumed one.

    deadline: a `time.time()` after which the run stops as if signalled (checkpoint, then RunInterrupted), so that a
    sweep fits a time-limited machine. A signal during the set-up stops the run before its first chunk.
    """
    with _StopOnSignal() as stop:
        start = time.time()
        trainer = make_train(config)
        if resume_dir is not None:
            state, done_iterations = _restore(trainer, resume_dir)
            run_dir = resume_dir
            runlog.truncate_metrics(run_dir, done_iterations)
            save_yaml(config, os.path.join(run_dir, "config.yaml"))
            print(f"resuming {run_dir} at iteration {done_iterations}", file=sys.stderr)
        else:
            run_dir = runlog.make_run_dir(config)
            state = jax.jit(jax.vmap(trainer.init))(_seed_keys(config))
            done_iterations = 0
        print(f"run directory {run_dir}; devices {jax.devices()}", file=sys.stderr)
        chunk = jax.jit(jax.vmap(trainer.train_chunk), donate_argnums=0).lower(state).compile()
        compile_s = time.time() - start
        print(f"compiled in {compile_s:.1f}s; {config.num_iterations} iterations of {config.batch_size} steps "
              f"x {config.seeds} seeds", file=sys.stderr)

        saver = checkpoint.Saver(run_dir, config.keep_checkpoints)
        sizes = (trainer.env.observation_size, trainer.env.action_size)

        def save(iteration: int) -> None:
            saved = time.time()
            saver.save(iteration, state, checkpoint.describe(config, *sizes, iteration))
            print(f"checkpoint {iteration} saved in {time.time() - saved:.2f}s "
                  f"({checkpoint.size_bytes(run_dir, iteration) / 2**20:.1f} MiB)", file=sys.stderr)

        def interrupted(iteration: int) -> RunInterrupted:
            return RunInterrupted(f"stopped by {stop.signal_name} after iteration {iteration}; checkpoint saved. "
                                  f"Resume with: python train.py --resume {run_dir}")

        writer = runlog.MetricsWriter(run_dir, config.tensorboard)
        progress = runlog.Progress(config.num_iterations * config.batch_size, config.progress)
        rows = runlog.read_metrics(writer.path)
        train_start = time.time()
        try:
            if stop.signal_name:
                if done_iterations not in checkpoint.saved_iterations(run_dir):
                    save(done_iterations)
                raise interrupted(done_iterations)
            for c in range(done_iterations // config.iterations_per_chunk, config.num_chunks):
                state, metrics = chunk(state)
                metrics = jax.device_get(metrics)
                iteration = (c + 1) * config.iterations_per_chunk
                chunk_rows = runlog.metric_rows(metrics, c * config.iterations_per_chunk, config.seed)
                elapsed = time.time() - train_start
                for row in chunk_rows:
                    row["wall_s"] = round(elapsed, 3)
                writer.write(chunk_rows)
                rows.extend(chunk_rows)
                _check_finite(metrics, c * config.iterations_per_chunk, config.seed, run_dir)
                last = iteration == config.num_iterations
                if deadline is not None and time.time() > deadline and not stop.signal_name:
                    stop.signal_name = "the deadline"
                if last or stop.signal_name or (config.checkpoint_every and iteration % config.checkpoint_every == 0):
                    save(iteration)
                steps = chunk_rows[-1]["env_steps"]
                recent = list(runlog.final_returns(rows, last=3).values())
                progress.update(steps, (steps - done_iterations * config.batch_size) * config.seeds / elapsed,
                                float(np.mean(recent)) if recent else None, elapsed)
                if stop.signal_name and not last:
                    raise interrupted(iteration)
        finally:
            progress.close()
            writer.close()
            saver.close()

    summary = _summary(config, run_dir, rows, compile_s, time.time() - train_start,
                       (config.num_iterations - done_iterations) * config.batch_size * config.seeds)
    if config.eval_episodes:
        summary.update(evaluate_final(trainer, state))
    with open(os.path.join(run_dir, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)
    return summary


def _check_finite(metrics, first_iteration: int, first_seed: int, run_dir: str) -> None:
    """Raise NonFiniteError naming the first iteration and seed of the chunk whose loss or parameters are not finite."""
    bad = ~np.asarray(metrics.finite)  # [seeds, iterations of the chunk]
    if not bad.any():
        return
    step = int(np.argmax(bad.any(axis=0)))
    seed_index = int(np.argmax(bad[:, step]))
    kept = checkpoint.saved_iterations(run_dir)
    raise NonFiniteError(
        f"non-finite loss or parameters at iteration {first_iteration + step + 1}, seed {first_seed + seed_index}; "
        "stopped without saving" + (f"; the last good checkpoint is iteration {kept[-1]}." if kept else ".")
    )


def _summary(config: Config, run_dir: str, rows: list[dict], compile_s: float, train_s: float, steps: int) -> dict:
    returns = runlog.final_returns(rows)
    values = list(returns.values())
    return {
        "run_dir": run_dir,
        "task": config.task,
        "algo": config.algo,
        "seeds": config.seeds,
        "env_steps": config.num_iterations * config.batch_size,
        "final_return_by_seed": {str(k): v for k, v in returns.items()},
        "mean_return": float(np.mean(values)) if values else None,
        "std_return": float(np.std(values)) if values else None,
        "compile_s": round(compile_s, 2),
        "train_s": round(train_s, 2),
        "sps": round(steps / max(train_s, 1e-9), 1),
        "device": str(jax.devices()[0]),
    }


def evaluate_final(trainer: Trainer, state) -> dict:
    """Deterministic mpc episodes of every seed's final policy (vmapped over seeds)."""
    from ppn_jax.evaluate import run_seeds
    from ppn_jax.trainer import current_log_std

    config = trainer.config
    keys = jax.vmap(jax.random.PRNGKey)(np.arange(config.seeds) + 10_000 + config.seed)
    results = run_seeds(
        trainer.env, trainer.network, state.params["net"],
        state.obs_stats if config.normalize_observations else None,
        jax.vmap(lambda s: current_log_std(config, s)[1])(state), state.hparams.obs_clip, keys,
        num_episodes=config.eval_episodes, episode_length=config.episode_length, deterministic=True,
    )
    per_seed = results.returns.mean(axis=1)
    return {
        "eval_return_by_seed": {str(config.seed + k): float(v) for k, v in enumerate(per_seed)},
        "eval_mean_return": float(per_seed.mean()),
        "eval_std_return": float(per_seed.std()),
    }
