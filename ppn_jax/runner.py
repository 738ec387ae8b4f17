"""Running a training job on the host: compile once, loop over chunks, log, checkpoint, stop cleanly, resume.

Exit conditions of `train_run`: it finishes (final checkpoint and summary.json written), it is interrupted by
Ctrl-C, SIGTERM or a callback that returns False (the current chunk finishes, a checkpoint is saved,
`RunInterrupted` is raised), or a loss or a parameter becomes non-finite (nothing is saved, the last good checkpoint
stays, `NonFiniteError` is raised).
"""

from __future__ import annotations

import functools
import os
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any, NamedTuple

import jax
import numpy as np

from ppn_jax import checkpoint, compiling, distributed, evaluate, parallel, plots, rundir, runlog, starts
from ppn_jax.config import Config, save_yaml
from ppn_jax.distributed import say
from ppn_jax.errors import NonFiniteError, OutOfMemory, RunInterrupted
from ppn_jax.program import init_args, init_program
from ppn_jax.trainer import Trainer, make_train


class _Member:
    """One run of a (possibly shared) program: its agents are `agents` of the stacked agent axis."""

    def __init__(self, config: Config, run_dir: str, agents: slice, whole: bool):
        self.config, self.run_dir, self.agents, self.whole = config, run_dir, agents, whole
        self.saver = checkpoint.Saver(run_dir, config.keep_checkpoints)
        self.writer = runlog.MetricsWriter(run_dir, config, primary=jax.process_index() == 0)
        self.rows = runlog.read_metrics(self.writer.path) if os.path.exists(self.writer.path) else []
        self.evaluations = (runlog.Evaluations(config, run_dir, primary=jax.process_index() == 0)
                            if config.eval_every else None)

    def take(self, tree):
        """This run's part of a stacked tree (leaves [agents, ...]); pass the tree through `parallel.on_host` first,
        once for all runs: slicing device arrays would compile a small program per leaf shape."""
        return tree if self.whole else jax.tree.map(lambda x: x[self.agents], tree)

    def close(self) -> None:
        self.writer.close()
        self.saver.close()


class ChunkEnd(NamedTuple):
    """What a callback of `train_run` is given after each chunk, once per run."""

    run_dir: str
    iteration: int  # iterations trained so far
    env_steps: int  # env steps per agent so far
    rows: list  # this chunk's metric rows, one per iteration and seed, as metrics.jsonl holds them
    state: Callable[[], Any]  # the run's training state, leaves [seeds, ...] (`params["net"]`: the network's)


Callback = Callable[[ChunkEnd], Any]  # returns False to stop the run after this chunk


def train_run(config: Config, resume_dir: str | None = None, overwrite: bool = False, env: Any = None,
              network: Any = None, callbacks: tuple[Callback, ...] = ()) -> dict:
    """Train `config.seeds` agents (vmapped), chunk by chunk, into a new run directory or a resumed one.

    overwrite: a new run may replace what its directory holds (otherwise it refuses a directory holding a run).
    env: an environment object with brax's `Env` interface to train on (`config.task` is then only its label).
    network: a `networks.Network` of your own to train (`make_train`'s).
    callbacks: called after each chunk's metrics are written and found finite, with a `ChunkEnd`; one that returns
    False stops the run as a signal does (a checkpoint, then RunInterrupted). A signal during the set-up stops the
    run before its first chunk.
    """
    return train_runs([config], [resume_dir], overwrite, env, network, callbacks)[0]


def _claim_request(config: Config, resume_dir: str | None, overwrite: bool) -> tuple[str, str]:
    """A run's (directory, claim mode) for `rundir.claim_runs`: a resumed run's as it is, a new run's refused where it
    holds a run unless `overwrite`."""
    if resume_dir is not None:
        return resume_dir, "resume"
    if config.run_name is None:
        return runlog.run_path(config), "unique"
    return runlog.run_path(config), "replace" if overwrite else "new"


def _prepare_dirs(configs: list[Config], resume_dirs: list[str | None], dirs: list[str], iteration: int) -> None:
    """Write each run's config.yaml; a resumed run's metrics lose the rows after its checkpoint (process 0; the
    others wait for it)."""
    for config, resume_dir, run_dir in zip(configs, resume_dirs, dirs, strict=True):
        if not distributed.is_primary():
            break
        with rundir.writing(f"the run directory {run_dir}"):
            if resume_dir is not None:
                runlog.truncate_metrics(run_dir, iteration)
                runlog.truncate_metrics(run_dir, iteration, runlog.EVALUATIONS_FILE)
                say(f"resuming {run_dir} at iteration {iteration}")
            save_yaml(config, os.path.join(run_dir, rundir.CONFIG_FILE))
    distributed.barrier("run directories prepared")


def train_runs(configs: list[Config], resume_dirs: list[str | None] | None = None, overwrite: bool = False,
               env: Any = None, network: Any = None, callbacks: tuple[Callback, ...] = ()) -> list[dict]:
    """Train several runs side by side in one compiled program, as `train_run` trains one.

    Their agents (each run's seeds) lie on one vmapped axis, each agent with its run's hyperparameters and variant
    (algorithm, depths, clipping); the update is sized for the deepest run (`program.program_shape`). Each run keeps
    its own directory, metrics, checkpoints and summary, as if it had trained alone. The runs may differ only in
    traced, variant and host fields but agree on `program.LOOP_FIELDS`, and resumed runs must have saved the same
    iteration. Returns their summaries.

    Every run directory is locked for the whole call (`rundir.claim`). Before the first write, a problem is a
    ConfigError, CheckpointError or RunDirError and leaves the directories as they were; during training a refused
    write is a WriteFailed naming the last good checkpoint.
    """
    resume_dirs = resume_dirs or [None] * len(configs)
    compiling.use_compilation_cache(configs[0].compilation_cache)
    with distributed.StopOnSignal() as stop:
        start = time.time()
        lead = configs[0]
        checkpoint.check_resumes(configs, resume_dirs)
        trainer = make_train(lead, tuple(configs[1:]), env, network)
        set_up = {"task": time.time() - start}  # the resume checks, then building the task, network and optimiser
        num_agents = sum(c.seeds for c in configs)
        layout = parallel.plan(lead, num_agents)
        requests = [_claim_request(c, d, overwrite) for c, d in zip(configs, resume_dirs, strict=True)]
        locks = rundir.claim_runs(requests)
        run_dirs = [lock.path for lock in locks]
        try:
            say(f"run director{'y' if len(configs) == 1 else 'ies'} {', '.join(run_dirs)}; {layout.describe()}")
            before_init = time.time()
            start_state = starts.start_states(trainer, configs, resume_dirs, layout)
            set_up["init"] = time.time() - before_init  # the restore, or the init program's compile and run
            say(f"compiling the training program ({runlog.count(num_agents, 'agent')}; tens of seconds on a CPU, "
                "a minute or two for a large MJX task)")
            compiled = compile_training(trainer, layout, parallel.stacked_shape(start_state.state, num_agents))
            _prepare_dirs(configs, resume_dirs, run_dirs, start_state.iteration)
        except BaseException as e:
            for lock, resume_dir in zip(locks, resume_dirs, strict=True):
                lock.abandon(discard=resume_dir is None)  # a new run's directory goes back to holding nothing
            if OutOfMemory.matches(e):
                raise OutOfMemory(e) from None
            raise
        try:
            timing = _report_start(start, set_up, compiled, configs)
            return _train(trainer, configs, run_dirs, layout, start_state.state, start_state.iteration, compiled,
                          timing, stop, callbacks)
        except BaseException as e:
            if not OutOfMemory.matches(e):
                raise
            for lock, resume_dir in zip(locks, resume_dirs, strict=True):
                if resume_dir is None and not checkpoint.saved_iterations(lock.path):
                    lock.abandon(discard=True)  # nothing trained: the same command may simply run again
            raise OutOfMemory(e) from None
        finally:
            for lock in locks:
                lock.release()


def compile_ahead(configs: list[Config]) -> None:
    """Compile the programs that `train_runs(configs)` will compile for these fresh runs, the init program and the
    training chunk, into JAX's persistent compilation cache, from which that call then reads them; nothing where
    the cache is off. A sweep runs this for its next program on a thread while one trains: XLA holds no Python
    lock while it compiles, and the card is not needed for it."""
    compiling.use_compilation_cache(configs[0].compilation_cache)
    if not jax.config.jax_compilation_cache_dir:
        return
    trainer = make_train(configs[0], tuple(configs[1:]))
    num_agents = sum(c.seeds for c in configs)
    layout = parallel.plan(configs[0], num_agents)
    args = init_args(configs)
    starts.compile_init(trainer, args, layout)
    compile_training(trainer, layout, parallel.stacked_shape(jax.eval_shape(init_program(trainer), *args), num_agents))


def compile_training(trainer: Trainer, layout, abstract_state) -> compiling.Compiled:
    """The training chunk of `trainer`'s agents compiled for a stacked state of this shape (leaves [agents, ...])
    laid out as the layout places it: one function, so that `compile_ahead` and a start compile the same program."""
    placed = parallel.abstract_placed(layout, abstract_state)
    return parallel.compile_chunk(layout, jax.vmap(trainer.train_chunk), placed)


def non_finite(metrics, first_iteration: int, first_seed: int, run_dir: str) -> str | None:
    """The sentence naming the first iteration and seed of a run's chunk whose loss or parameters are not finite, or
    None where all are finite."""
    bad = ~np.asarray(metrics.finite)  # [seeds, iterations of the chunk]
    if not bad.any():
        return None
    step = int(np.argmax(bad.any(axis=0)))
    seed_index = int(np.argmax(bad[:, step]))
    kept = checkpoint.saved_iterations(run_dir)
    return (f"{run_dir}: non-finite loss or parameters at iteration {first_iteration + step + 1}, seed "
            f"{first_seed + seed_index}; stopped without saving"
            + (f"; the last good checkpoint is iteration {kept[-1]}." if kept else "."))


def _report_start(start: float, set_up: dict, compiled: compiling.Compiled, configs: list[Config]
                  ) -> runlog.StartTiming:
    """The "compiled in" line: the start's seconds by part (the task; the restore or the init program; the training
    program's trace and XLA's compile or cache read; "other" for checks, locks and config files)."""
    compile_s = time.time() - start
    parts = {**set_up, "trace": compiled.trace_s, "xla": compiled.xla_s}
    parts["other"] = compile_s - sum(parts.values())
    lead = configs[0]
    say(f"compiled in {compile_s:.1f}s (task {parts['task']:.1f}s, init {parts['init']:.1f}s, tracing "
        f"{parts['trace']:.1f}s, XLA {parts['xla']:.1f}s, other {parts['other']:.1f}s); "
        f"{lead.num_iterations} iterations of {lead.batch_size} steps x "
        f"{runlog.count(sum(c.seeds for c in configs), 'agent')}")
    return runlog.StartTiming(compile_s, {name: round(seconds, 2) for name, seconds in parts.items()})


class _ChunkDone(NamedTuple):
    """A trained chunk, as the loop's steps read it."""

    first_iteration: int  # iterations trained before it
    iteration: int  # iterations trained after it
    metrics: Any  # its IterationMetrics on the host, leaves [agents, iterations of the chunk]
    elapsed: float  # seconds since training started
    last: bool  # the run's last chunk
    stopping: bool = False  # the run stops after it (a signal or a callback), decided once per chunk


def _train(trainer: Trainer, configs: list[Config], run_dirs: list[str], layout, state, done_iterations: int,
           compiled: compiling.Compiled, timing: runlog.StartTiming, stop: distributed.StopOnSignal,
           callbacks: tuple[Callback, ...]) -> list[dict]:
    """The chunk loop of `train_runs` over prepared, locked run directories, then the runs' summaries."""
    lead = configs[0]
    num_agents = sum(c.seeds for c in configs)
    state = parallel.place(layout, state)
    bounds = np.cumsum([0] + [c.seeds for c in configs])
    chunk = compiled.call

    sizes = (trainer.obs_size, trainer.action_size)
    members = []
    with rundir.writing("the run's metrics"):
        for k, (config, run_dir) in enumerate(zip(configs, run_dirs, strict=True)):
            members.append(_Member(config, run_dir, slice(bounds[k], bounds[k + 1]), len(configs) == 1))

    def shared(tree):
        """`tree` ready for `_Member.take`: copied to the host once where several runs share it."""
        return tree if len(members) == 1 else parallel.on_host(tree)

    def save(iteration: int, savers: list[_Member]) -> None:
        if not savers:  # every run of the program has stopped: nothing to save, nothing to report
            return
        saved = time.time()
        whole = shared(state)
        for m in savers:
            m.saver.save(iteration, m.take(whole), checkpoint.describe(m.config, *sizes, iteration))
        say(f"checkpoint {iteration} saved in {time.time() - saved:.2f}s "
            f"({sum(checkpoint.size_bytes(m.run_dir, iteration) for m in savers) / 2**20:.1f} MiB)")

    def evaluate_at(iteration: int, final: dict | None = None) -> None:
        """Evaluate each run's state at `iteration` (`final`: the final evaluation's results by run directory, done
        already) and record it into the run's evaluations."""
        evaluated = None if final else shared(evaluate.evaluated_part(state))
        whole = shared(state)
        for m in members:
            result = final[m.run_dir] if final else evaluate.evaluate_final(trainer, m.config, m.take(evaluated))
            if m.evaluations is not None:
                better = m.evaluations.record(iteration, result, m.take(whole),
                                              checkpoint.describe(m.config, *sizes, iteration))
                say(f"evaluation at iteration {iteration}: return {result['eval_mean_return']:.2f} +- "
                    f"{result['eval_std_return']:.2f} over {m.config.seeds} seed{'s' * (m.config.seeds > 1)}"
                    + (f", the best so far (kept in {os.path.join(m.run_dir, runlog.BEST_DIR)})" if better else ""))

    def interrupted(iteration: int) -> RunInterrupted:
        return RunInterrupted(stop.signal_name, iteration, [m.run_dir for m in members])

    steps_per_env = lead.num_iterations * lead.unroll_length
    if steps_per_env < lead.episode_length:
        say(f"warning: each env takes {steps_per_env} steps in this run, fewer than the {lead.episode_length}-step "
            "time limit, so only episodes that terminate early end; the progress line shows the return of the "
            "episodes in progress until one does")
    progress = runlog.Progress(lead.num_iterations * lead.batch_size, lead.progress and jax.process_index() == 0,
                               done_iterations * lead.batch_size)
    evaluating = any(m.config.eval_episodes for m in members)
    # The evaluations' programs compile on this thread pool while the chunks train: on a GPU the host waits then.
    evaluation_pool = ThreadPoolExecutor(1, thread_name_prefix="evaluation-compile")

    # The loop's steps after each chunk, in order: those before the stop is decided, then those after it.
    def write_metrics(done: _ChunkDone) -> None:
        for m in members:
            rows = runlog.metric_rows(m.take(done.metrics), done.first_iteration, m.config.seed)
            for row in rows:
                row["wall_s"] = round(done.elapsed, 3)
            m.writer.write(rows)
            m.rows.extend(rows)

    def check_finite(done: _ChunkDone) -> None:
        failures = {m: non_finite(m.take(done.metrics), done.first_iteration, m.config.seed, m.run_dir)
                    for m in members}
        failed = [m for m in members if failures[m]]
        if failed:
            healthy = [m for m in members if m not in failed]
            save(done.iteration, healthy)  # their agents are fine: they can go on from here without the failed run
            raise NonFiniteError(failures[failed[0]] + (
                f" The other runs of its program ({', '.join(m.run_dir for m in healthy)}) were finite and saved "
                f"iteration {done.iteration}." if healthy else ""), failed[0].run_dir)

    def call_back(done: _ChunkDone) -> None:
        on_host = functools.cache(lambda: shared(state))  # copied once a callback asks for it (a deadline never does)
        for m in members:
            end = ChunkEnd(m.run_dir, done.iteration, done.iteration * lead.batch_size,
                           m.rows[-(done.iteration - done.first_iteration) * m.config.seeds:],
                           lambda m=m: m.take(on_host()))
            if any([callback(end) is False for callback in callbacks]) and not stop.signal_name:
                stop.signal_name = "a callback"

    def save_checkpoint(done: _ChunkDone) -> None:
        if done.last or done.stopping or (lead.checkpoint_every and done.iteration % lead.checkpoint_every == 0):
            save(done.iteration, members)

    def evaluate_during_training(done: _ChunkDone) -> None:
        if lead.eval_every and done.iteration % lead.eval_every == 0 and not (done.last or done.stopping):
            evaluate_at(done.iteration)  # the last iteration's is the final evaluation, after the loop

    def show_progress(done: _ChunkDone) -> None:
        steps = done.iteration * lead.batch_size
        recent = list(runlog.final_returns(members[0].rows, last=3).values())
        running = [row["return_in_progress"] for row in members[0].rows[-members[0].config.seeds:]]
        progress.update(steps, (steps - done_iterations * lead.batch_size) / done.elapsed,
                        float(np.mean(recent)) if recent else None, done.elapsed, float(np.mean(running)))

    train_start = time.time()
    trained = False
    try:
        if stop.agreed():
            if any(done_iterations not in checkpoint.saved_iterations(d) for d in run_dirs):
                save(done_iterations, members)
            raise interrupted(done_iterations)
        per_chunk = lead.iterations_per_chunk
        for c in range(done_iterations // per_chunk, lead.num_chunks):
            state, metrics = chunk(state)
            if evaluating and c == done_iterations // per_chunk:  # traced here while the device runs the chunk
                evaluate.compile_final_evaluations(evaluation_pool, trainer, members, state)
            done = _ChunkDone(c * per_chunk, (c + 1) * per_chunk, parallel.to_host(metrics),
                              time.time() - train_start, (c + 1) * per_chunk == lead.num_iterations)
            for step in (write_metrics, check_finite, call_back):
                step(done)
            done = done._replace(stopping=stop.agreed())
            for step in (save_checkpoint, evaluate_during_training, show_progress):
                step(done)
            if done.stopping and not done.last:
                raise interrupted(done.iteration)
        trained = True
    except (OSError, rundir.RunDirError) as e:
        raise checkpoint.write_failed(e, run_dirs) from None
    finally:
        evaluation_pool.shutdown(wait=False)  # a stop need not wait here for an evaluation it will not run
        progress.close()
        for m in members:
            m.close()
            if m.evaluations is not None and not trained:  # else the final evaluation records into it first
                m.evaluations.close()

    train_s = time.time() - train_start
    steps = (lead.num_iterations - done_iterations) * lead.batch_size
    summaries = []
    final = shared(evaluate.evaluated_part(state)) if evaluating else None
    finals = {}
    for m in members:
        if m.config.eval_episodes:
            evaluated = time.time()
            finals[m.run_dir] = {**evaluate.evaluate_final(trainer, m.config, m.take(final)),
                                 "eval_s": round(time.time() - evaluated, 2)}
    if lead.eval_every:
        try:
            evaluate_at(lead.num_iterations, finals)
        except (OSError, rundir.RunDirError) as e:
            raise checkpoint.write_failed(e, run_dirs) from None
        finally:
            for m in members:
                m.evaluations.close()
    for m in members:
        summary = runlog.run_summary(m.config, m.run_dir, m.rows, timing, train_s, steps * m.config.seeds)
        summary["trained_from_iteration"] = done_iterations  # a resumed run's train_s and sps cover only this part
        if len(members) > 1:
            summary["program_sps"] = round(steps * num_agents / max(train_s, 1e-9), 1)
            summary["shared_program_with"] = [o.run_dir for o in members if o is not m]
        summary.update(finals.get(m.run_dir, {}))
        if jax.process_index() == 0:
            try:
                runlog.write_json(os.path.join(m.run_dir, "summary.json"), summary, indent=2)
                plots.write_run_figures(m.run_dir, m.rows, summary)
            except OSError as e:
                raise checkpoint.write_failed(e, run_dirs) from None
        summaries.append(summary)
    return summaries


