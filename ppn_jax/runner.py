"""Running a training job on the host: compile once, loop over chunks, log, checkpoint, stop cleanly, resume.

Exit conditions of `train_run`: it finishes (final checkpoint and summary.json written), it is interrupted by
Ctrl-C or SIGTERM (the current chunk finishes, a checkpoint is saved, `RunInterrupted` is raised), or a loss or a
parameter becomes non-finite (nothing is saved, the last good checkpoint stays, `NonFiniteError` is raised).
"""

from __future__ import annotations

import os
import signal
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from ppn_jax import checkpoint, parallel, runlog
from ppn_jax.config import Config, ConfigError, hyperparams, load_yaml, save_yaml
from ppn_jax.trainer import Trainer, make_train

# Fields a resumed run may change: none of them changes the compiled shapes or the algorithm.
RESUMABLE_FIELDS = ("total_steps", "progress", "tensorboard", "eval_episodes", "checkpoint_every",
                    "keep_checkpoints", "parallel", "num_devices", "unroll_depth")


class RunInterrupted(Exception):
    """Stopped by a signal or the deadline after saving a checkpoint; the message says how to resume."""

    def __init__(self, reason: str, iteration: int, run_dirs: list[str]):
        resume = " and ".join(f"python train.py --resume {d}" for d in run_dirs)
        super().__init__(f"stopped by {reason} after iteration {iteration}; checkpoint saved. Resume with: {resume}")
        self.reason, self.iteration, self.run_dirs = reason, iteration, run_dirs


class NonFiniteError(Exception):
    """A loss or a parameter of the run in `run_dir` became NaN or infinite."""

    def __init__(self, message: str, run_dir: str):
        super().__init__(message)
        self.run_dir = run_dir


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


def _seed_hyperparams(config: Config):
    return jax.tree.map(lambda x: jnp.broadcast_to(x, (config.seeds,) + x.shape), hyperparams(config))


def _stack(trees):
    return trees[0] if len(trees) == 1 else jax.tree.map(lambda *xs: jnp.concatenate(xs), *trees)


def _restore(trainer: Trainer, config: Config, run_dir: str, layout: parallel.Plan | None = None):
    """(state, iteration) of a run's newest checkpoint, after checking it belongs to this task and size; its arrays
    replicated over the layout's devices (whatever devices it was saved from), one device without a layout."""
    iteration = checkpoint.latest_iteration(run_dir)
    meta = checkpoint.read_meta(run_dir, iteration)
    checkpoint.check_compatible(meta, config, trainer.obs_size, trainer.action_size, run_dir)
    abstract = jax.eval_shape(jax.vmap(trainer.init), _seed_keys(config), _seed_hyperparams(config))
    layout = layout or parallel.plan(config.replace(parallel="none"), config.seeds)
    return checkpoint.restore_state(run_dir, iteration, parallel.replicated(layout, abstract)), iteration


class _Member:
    """One run of a (possibly shared) program: its agents are `agents` of the stacked agent axis."""

    def __init__(self, config: Config, run_dir: str, agents: slice, whole: bool):
        self.config, self.run_dir, self.agents, self.whole = config, run_dir, agents, whole
        self.saver = checkpoint.Saver(run_dir, config.keep_checkpoints)
        self.writer = runlog.MetricsWriter(run_dir, config.tensorboard, primary=jax.process_index() == 0)
        self.rows = runlog.read_metrics(self.writer.path) if os.path.exists(self.writer.path) else []

    def take(self, tree):
        """This run's part of a stacked tree (leaves [agents, ...])."""
        return tree if self.whole else jax.tree.map(lambda x: x[self.agents], tree)

    def close(self) -> None:
        self.writer.close()
        self.saver.close()


def train_run(config: Config, resume_dir: str | None = None, deadline: float | None = None) -> dict:
    """Train `config.seeds` agents (vmapped), chunk by chunk, into a new run directory or a resumed one.

    deadline: a `time.time()` after which the run stops as if signalled (checkpoint, then RunInterrupted), so that a
    sweep fits a time-limited machine. A signal during the set-up stops the run before its first chunk.
    """
    return train_runs([config], [resume_dir], deadline)[0]


def train_runs(configs: list[Config], resume_dirs: list[str | None] | None = None,
               deadline: float | None = None) -> list[dict]:
    """Train several runs side by side in one compiled program, as `train_run` trains one.

    Their agents (each run's seeds) lie on one vmapped axis, each agent with its run's hyperparameters and variant
    (algorithm, depths, clipping); the update is sized for the deepest run (`config.program_shape`). Each run keeps
    its own directory, metrics, checkpoints and summary, as if it had trained alone. The runs may differ only in
    traced, variant and host fields, and resumed runs must have saved the same iteration. Returns their summaries.
    """
    resume_dirs = resume_dirs or [None] * len(configs)
    with _StopOnSignal() as stop:
        start = time.time()
        lead = configs[0]
        trainer = make_train(lead, tuple(configs[1:]))
        num_agents = sum(c.seeds for c in configs)
        layout = parallel.plan(lead, num_agents)
        restored = {}
        for config, resume_dir in zip(configs, resume_dirs, strict=True):
            if resume_dir is not None:
                restored[resume_dir] = _restore(trainer, config, resume_dir, layout)
        saved = {i for _, i in restored.values()} | ({0} if None in resume_dirs else set())
        if len(saved) > 1:
            iterations = ", ".join(f"{d}: {i}" for d, (_, i) in restored.items())
            raise ConfigError(f"runs resumed together must have saved the same iteration ({iterations}); resume "
                              "them apart.")
        fresh = [c for c, r in zip(configs, resume_dirs, strict=True) if r is None]
        if fresh:
            keys = jnp.concatenate([_seed_keys(c) for c in fresh])
            initial = jax.jit(jax.vmap(trainer.init), out_shardings=parallel.everywhere(layout))(
                keys, _stack([_seed_hyperparams(c) for c in fresh]))
        states, run_dirs, first_fresh = [], [], 0
        for config, resume_dir in zip(configs, resume_dirs, strict=True):
            if resume_dir is None:
                agents = slice(first_fresh, first_fresh + config.seeds)
                states.append(initial if len(fresh) == 1 else jax.tree.map(lambda x, a=agents: x[a], initial))
                first_fresh += config.seeds
                run_dirs.append(runlog.make_run_dir(config))
                continue
            state, iteration = restored[resume_dir]
            states.append(state)
            run_dirs.append(resume_dir)
            runlog.truncate_metrics(resume_dir, iteration)
            save_yaml(config, os.path.join(resume_dir, "config.yaml"))
            print(f"resuming {resume_dir} at iteration {iteration}", file=sys.stderr)
        done_iterations = saved.pop()
        state = parallel.place(layout, _stack(states))
        bounds = np.cumsum([0] + [c.seeds for c in configs])
        print(f"run director{'y' if len(configs) == 1 else 'ies'} {', '.join(run_dirs)}; {layout.describe()}",
              file=sys.stderr)
        chunk = parallel.compile_chunk(layout, jax.vmap(trainer.train_chunk), state)
        compile_s = time.time() - start
        print(f"compiled in {compile_s:.1f}s; {lead.num_iterations} iterations of {lead.batch_size} steps "
              f"x {num_agents} agents", file=sys.stderr)

        sizes = (trainer.obs_size, trainer.action_size)
        members = []
        for k, (config, run_dir) in enumerate(zip(configs, run_dirs, strict=True)):
            members.append(_Member(config, run_dir, slice(bounds[k], bounds[k + 1]), len(configs) == 1))

        def save(iteration: int) -> None:
            saved = time.time()
            for m in members:
                m.saver.save(iteration, m.take(state), checkpoint.describe(m.config, *sizes, iteration))
            print(f"checkpoint {iteration} saved in {time.time() - saved:.2f}s "
                  f"({sum(checkpoint.size_bytes(m.run_dir, iteration) for m in members) / 2**20:.1f} MiB)",
                  file=sys.stderr)

        def interrupted(iteration: int) -> RunInterrupted:
            return RunInterrupted(stop.signal_name, iteration, [m.run_dir for m in members])

        progress = runlog.Progress(lead.num_iterations * lead.batch_size, lead.progress and jax.process_index() == 0)
        train_start = time.time()
        try:
            if stop.signal_name:
                if any(done_iterations not in checkpoint.saved_iterations(d) for d in run_dirs):
                    save(done_iterations)
                raise interrupted(done_iterations)
            per_chunk = lead.iterations_per_chunk
            for c in range(done_iterations // per_chunk, lead.num_chunks):
                state, metrics = chunk(state)
                metrics = parallel.to_host(metrics)
                iteration = (c + 1) * per_chunk
                elapsed = time.time() - train_start
                for m in members:
                    chunk_rows = runlog.metric_rows(m.take(metrics), c * per_chunk, m.config.seed)
                    for row in chunk_rows:
                        row["wall_s"] = round(elapsed, 3)
                    m.writer.write(chunk_rows)
                    m.rows.extend(chunk_rows)
                for m in members:
                    _check_finite(m.take(metrics), c * per_chunk, m.config.seed, m.run_dir)
                last = iteration == lead.num_iterations
                if deadline is not None and time.time() > deadline and not stop.signal_name:
                    stop.signal_name = "the deadline"
                if last or stop.signal_name or (lead.checkpoint_every and iteration % lead.checkpoint_every == 0):
                    save(iteration)
                steps = iteration * lead.batch_size
                recent = list(runlog.final_returns(members[0].rows, last=3).values())
                progress.update(steps, (steps - done_iterations * lead.batch_size) * num_agents / elapsed,
                                float(np.mean(recent)) if recent else None, elapsed)
                if stop.signal_name and not last:
                    raise interrupted(iteration)
        finally:
            progress.close()
            for m in members:
                m.close()

    train_s = time.time() - train_start
    steps = (lead.num_iterations - done_iterations) * lead.batch_size
    summaries = []
    for m in members:
        summary = _summary(m.config, m.run_dir, m.rows, compile_s, train_s, steps * m.config.seeds)
        summary["trained_from_iteration"] = done_iterations  # a resumed run's train_s and sps cover only this part
        if len(members) > 1:
            summary["program_sps"] = round(steps * num_agents / max(train_s, 1e-9), 1)
            summary["shared_program_with"] = [o.run_dir for o in members if o is not m]
        if m.config.eval_episodes:
            summary.update(evaluate_final(trainer, m.config, m.take(state)))
        if jax.process_index() == 0:
            runlog.write_json(os.path.join(m.run_dir, "summary.json"), summary, indent=2)
        summaries.append(summary)
    return summaries


def _check_finite(metrics, first_iteration: int, first_seed: int, run_dir: str) -> None:
    """Raise NonFiniteError naming the first iteration and seed of the chunk whose loss or parameters are not finite."""
    bad = ~np.asarray(metrics.finite)  # [seeds, iterations of the chunk]
    if not bad.any():
        return
    step = int(np.argmax(bad.any(axis=0)))
    seed_index = int(np.argmax(bad[:, step]))
    kept = checkpoint.saved_iterations(run_dir)
    raise NonFiniteError(
        f"{run_dir}: non-finite loss or parameters at iteration {first_iteration + step + 1}, seed "
        f"{first_seed + seed_index}; stopped without saving"
        + (f"; the last good checkpoint is iteration {kept[-1]}." if kept else "."),
        run_dir,
    )


def _summary(config: Config, run_dir: str, rows: list[dict], compile_s: float, train_s: float, steps: int) -> dict:
    return {
        "run_dir": run_dir,
        "task": config.task,
        "algo": config.algo,
        "seeds": config.seeds,
        "env_steps": config.num_iterations * config.batch_size,
        **runlog.return_summary(rows),
        "compile_s": round(compile_s, 2),
        "train_s": round(train_s, 2),
        "sps": round(steps / max(train_s, 1e-9), 1),
        "device": str(jax.devices()[0]),
    }


def evaluate_final(trainer: Trainer, config: Config, state) -> dict:
    """Deterministic mpc episodes of every seed's final policy (vmapped over seeds) of the run `config`."""
    from ppn_jax.evaluate import run_seeds
    from ppn_jax.trainer import current_log_std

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
