"""Running a training job on the host: compile once, loop over chunks, log, checkpoint, stop cleanly, resume.

Exit conditions of `train_run`: it finishes (final checkpoint and summary.json written), it is interrupted by
Ctrl-C or SIGTERM (the current chunk finishes, a checkpoint is saved, `RunInterrupted` is raised), or a loss or a
parameter becomes non-finite (nothing is saved, the last good checkpoint stays, `NonFiniteError` is raised).
"""

from __future__ import annotations

import concurrent.futures
import os
import signal
import sys
import time
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ppn_jax import analysis, checkpoint, compiling, distributed, parallel, rundir, runlog
from ppn_jax.config import Config, ConfigError, save_yaml
from ppn_jax.program import agent_seeds, hyperparams
from ppn_jax.trainer import Trainer, make_train


class RunInterrupted(Exception):
    """Stopped by a signal or the deadline after saving a checkpoint; the message says how to resume."""

    def __init__(self, reason: str, iteration: int, run_dirs: list[str]):
        resume = " and ".join(f"python train.py --resume {d}" for d in run_dirs)
        super().__init__(f"stopped by {reason} after iteration {iteration}; checkpoint saved. Resume with: {resume}")
        self.reason, self.iteration, self.run_dirs = reason, iteration, run_dirs


class WriteFailed(Exception):
    """The file system refused a write during training; the message names the path and the last good checkpoint."""


class OutOfMemory(Exception):
    """The device had too little memory for the program (XLA's RESOURCE_EXHAUSTED), in one sentence."""

    def __init__(self, error: BaseException):
        first_line = str(error).strip().splitlines()[0][:200]
        super().__init__(f"the device ran out of memory ({first_line}); lower num_envs, unroll_length or seeds, or "
                         "spread the program over more devices (parallel, num_devices)")

    @staticmethod
    def matches(error: BaseException) -> bool:
        return isinstance(error, RuntimeError) and "RESOURCE_EXHAUSTED" in str(error)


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
        _say(f"\n{self.signal_name} received: finishing the current chunk, then saving.")

    def __exit__(self, *exc):
        for s, handler in self._previous.items():
            signal.signal(s, handler)


def _init_program(trainer: Trainer):
    """The trainer's init over agents, from their seeds ([N] uint32, `agent_seeds`) and hyperparameters."""
    def init(seed, hp):
        return trainer.init(jax.random.PRNGKey(seed), hp)

    return jax.vmap(init)


def _init_args(configs: list[Config]):
    """The init program's arguments for the agents of `configs`, in order: numpy arrays made on the host."""
    seeds = np.concatenate([agent_seeds(c.seed, c.seeds) for c in configs])
    per_run = [jax.tree.map(lambda x, n=c.seeds: np.broadcast_to(x, (n,) + x.shape), hyperparams(c)) for c in configs]
    return seeds, jax.tree.map(lambda *xs: np.concatenate(xs), *per_run)


def _stack_on_host(trees):
    """The trees' leaves joined on their agent axis, through host memory: joining device arrays op by op would
    compile a small program per leaf shape (a hundred or more for an MJX state)."""
    return trees[0] if len(trees) == 1 else jax.tree.map(lambda *xs: np.concatenate([np.asarray(x) for x in xs]),
                                                         *trees)


def _restore(trainer: Trainer, config: Config, run_dir: str, layout: parallel.Plan):
    """(state, iteration) of a run's newest checkpoint, after checking it belongs to this task and size; its arrays
    replicated over the layout's devices (whatever devices it was saved from). The hyperparameters are the config's:
    a resume may extend total_steps, which stretches the schedules."""
    iteration = checkpoint.latest_iteration(run_dir)
    meta = checkpoint.read_meta(run_dir, iteration)
    checkpoint.check_compatible(meta, config, run_dir, trainer.obs_size, trainer.action_size)
    seeds, hparams = _init_args([config])
    abstract = jax.eval_shape(_init_program(trainer), seeds, hparams)
    state = checkpoint.restore_state(run_dir, iteration, parallel.replicated(layout, abstract))
    return state.replace(hparams=hparams), iteration


def _held_here(x) -> bool:
    """Whether this process holds all of `x` (numpy, or a jax array on this process's devices only)."""
    return getattr(x, "is_fully_addressable", True)


def _on_host(tree):
    """The tree's leaves that this process holds whole, as numpy (one copy, for several runs to slice); leaves
    spread over processes stay as they are."""
    return jax.tree.map(lambda x: np.asarray(x) if _held_here(x) else x, tree)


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
        """This run's part of a stacked tree (leaves [agents, ...]); pass the tree through `_on_host` first, once
        for all runs: slicing device arrays would compile a small program per leaf shape."""
        return tree if self.whole else jax.tree.map(lambda x: x[self.agents], tree)

    def close(self) -> None:
        self.writer.close()
        self.saver.close()


def train_run(config: Config, resume_dir: str | None = None, deadline: float | None = None,
              overwrite: bool = False, env: Any = None, network: Any = None) -> dict:
    """Train `config.seeds` agents (vmapped), chunk by chunk, into a new run directory or a resumed one.

    deadline: a `time.time()` after which the run stops as if signalled (checkpoint, then RunInterrupted), so that a
    sweep fits a time-limited machine. A signal during the set-up stops the run before its first chunk.
    overwrite: a new run may replace what its directory holds (otherwise it refuses a directory holding a run).
    env: an environment object with brax's `Env` interface to train on (`config.task` is then only its label).
    network: a `networks.Network` of your own to train (`make_train`'s).
    """
    return train_runs([config], [resume_dir], deadline, overwrite, env, network)[0]


def _say(message: str) -> None:
    """A line of the run's log on stderr (process 0 alone speaks for a multi-process run)."""
    if distributed.is_primary():
        print(message, file=sys.stderr)


def _claim(configs: list[Config], resume_dirs: list[str | None], overwrite: bool) -> list[rundir.Lock]:
    """Lock every run's directory for this process: new runs' (refusing one that holds a run unless `overwrite`),
    resumed runs' as they are. On failure the locks taken are given up and nothing is left behind.

    In a multi-process run process 0 claims the directories and tells the others their paths (or its error), so
    that every process trains into the same directories and only one holds them."""
    if jax.process_count() > 1:
        if distributed.is_primary():
            try:
                locks = _claim_here(configs, resume_dirs, overwrite)
                answer = "\0".join(["ok", *(lock.path for lock in locks)])
            except rundir.RunDirError as e:
                answer = f"error\0{e}"
            shared = distributed.broadcast_text(answer)
        else:
            shared = distributed.broadcast_text("")
        status, *rest = shared.split("\0")
        if status == "error":
            raise rundir.RunDirError(rest[0])
        return locks if distributed.is_primary() else [rundir.Lock.held_elsewhere(path) for path in rest]
    return _claim_here(configs, resume_dirs, overwrite)


def _claim_here(configs: list[Config], resume_dirs: list[str | None], overwrite: bool) -> list[rundir.Lock]:
    locks: list[rundir.Lock] = []
    try:
        for config, resume_dir in zip(configs, resume_dirs, strict=True):
            if resume_dir is None and config.run_name is None:  # a default name, unique even within one second
                locks.append(rundir.claim_unique(runlog.run_path(config)))
            elif resume_dir is None:
                locks.append(rundir.claim(runlog.run_path(config), "replace" if overwrite else "new"))
            else:
                locks.append(rundir.claim(resume_dir, "resume"))
    except rundir.RunDirError:
        for lock in locks:
            lock.abandon()
        raise
    return locks


def check_resumes(configs: list[Config], resume_dirs: list[str | None]) -> None:
    """CheckpointError for a resume whose newest checkpoint has no readable record or was made for another task
    or seed count; found before the task's environment is built (tens of seconds for a large MJX task on a CPU)."""
    for config, resume_dir in zip(configs, resume_dirs, strict=True):
        if resume_dir is not None:
            iteration = checkpoint.latest_iteration(resume_dir)
            checkpoint.check_compatible(checkpoint.read_meta(resume_dir, iteration), config, resume_dir)


def _check_length(config: Config, run_dir: str, iteration: int) -> None:
    """ConfigError for a resume whose total_steps the saved run has already reached or passed."""
    if iteration < config.num_iterations:
        return
    if iteration == config.num_iterations:
        raise ConfigError(f"{run_dir} has finished its {iteration} iterations; to train it further, resume with a "
                          f"larger --total_steps (now {config.total_steps}).")
    raise ConfigError(f"total_steps={config.total_steps} ({config.num_iterations} iterations) is not accepted for "
                      f"{run_dir}, whose newest checkpoint is iteration {iteration}; a resume cannot shorten a run.")


class _Start(NamedTuple):
    """Where the runs start: their stacked state, the iteration they share, what `alongside` returned, and the
    seconds of XLA's compile of the init program on its own thread (0 when every run resumes)."""

    state: Any
    iteration: int
    alongside: Any
    init_xla_s: float


def _start_states(trainer: Trainer, configs: list[Config], resume_dirs: list[str | None], layout,
                  alongside: Callable[[Any], Any]) -> _Start:
    """The runs' starting state, their agents stacked in the runs' order: resumed runs restored and verified first
    (a refused resume raises before anything compiles), then the fresh runs' init program traced, compiled by XLA
    on a thread of its own while `alongside(abstract_state)` runs on this one (given the stacked state's shapes
    and dtypes), and run. Most of a fresh start's init is XLA's compile of the MJX reset, which holds no Python
    lock, so it overlaps the training program's trace and compile. Writes nothing: a damaged checkpoint or a
    refused resume leaves every directory as it was."""
    restored = {d: _restore(trainer, c, d, layout) for c, d in zip(configs, resume_dirs, strict=True) if d}
    for config, resume_dir in zip(configs, resume_dirs, strict=True):
        if resume_dir is not None:
            _check_length(config, resume_dir, restored[resume_dir][1])
    saved = {i for _, i in restored.values()} | ({0} if None in resume_dirs else set())
    if len(saved) > 1:
        iterations = ", ".join(f"{d}: {i}" for d, (_, i) in restored.items())
        raise ConfigError(f"runs resumed together must have saved the same iteration ({iterations}); resume "
                          "them apart.")
    fresh = [c for c, r in zip(configs, resume_dirs, strict=True) if r is None]
    if not fresh:
        state = _stack_on_host([restored[d][0] for d in resume_dirs])
        return _Start(state, saved.pop(), alongside(_stacked_shape(state, len(state.env_steps))), 0.0)
    args = _init_args(fresh)
    # Traced and lowered here, under this thread's JAX settings; only XLA's compile runs on the other thread.
    lowered = compiling.lower_program(_init_program(trainer), args, out_shardings=parallel.everywhere(layout))
    with concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="init-compile") as pool:
        init_compile = pool.submit(lowered.compile)
        beside = alongside(_stacked_shape(lowered.out_shape, sum(c.seeds for c in configs)))
        init = init_compile.result()
    initial = init.call(*args)
    if len(fresh) == len(configs):
        return _Start(initial, 0, beside, init.xla_s)
    states, first_fresh = [], 0
    for config, resume_dir in zip(configs, resume_dirs, strict=True):
        if resume_dir is None:
            agents = slice(first_fresh, first_fresh + config.seeds)
            states.append(jax.tree.map(lambda x, a=agents: np.asarray(x)[a], initial))
            first_fresh += config.seeds
        else:
            states.append(restored[resume_dir][0])
    return _Start(_stack_on_host(states), saved.pop(), beside, init.xla_s)


def _stacked_shape(tree, num_agents: int):
    """ShapeDtypeStructs of a stacked state (leaves [agents, ...]) with `num_agents` agents."""
    return jax.tree.map(lambda x: jax.ShapeDtypeStruct((num_agents,) + tuple(x.shape[1:]), x.dtype,
                                                       weak_type=getattr(x, "weak_type", False)), tree)


def _prepare_dirs(configs: list[Config], resume_dirs: list[str | None], dirs: list[str], iteration: int) -> None:
    """Write each run's config.yaml; a resumed run's metrics lose the rows after its checkpoint (process 0; the
    others wait for it)."""
    if not distributed.is_primary():
        distributed.barrier("run directories prepared")
        return
    for config, resume_dir, run_dir in zip(configs, resume_dirs, dirs, strict=True):
        with rundir.writing(f"the run directory {run_dir}"):
            if resume_dir is not None:
                runlog.truncate_metrics(run_dir, iteration)
                runlog.truncate_metrics(run_dir, iteration, runlog.EVALUATIONS_FILE)
                _say(f"resuming {run_dir} at iteration {iteration}")
            save_yaml(config, os.path.join(run_dir, rundir.CONFIG_FILE))
    distributed.barrier("run directories prepared")


def train_runs(configs: list[Config], resume_dirs: list[str | None] | None = None,
               deadline: float | None = None, overwrite: bool = False, env: Any = None,
               network: Any = None) -> list[dict]:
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
    with _StopOnSignal() as stop:
        start = time.time()
        lead = configs[0]
        check_resumes(configs, resume_dirs)
        trainer = make_train(lead, tuple(configs[1:]), env, network)
        set_up = {"task": time.time() - start}  # the resume checks, then building the task, network and optimiser
        num_agents = sum(c.seeds for c in configs)
        layout = parallel.plan(lead, num_agents)
        locks = _claim(configs, resume_dirs, overwrite)
        run_dirs = [lock.path for lock in locks]
        try:
            _say(f"run director{'y' if len(configs) == 1 else 'ies'} {', '.join(run_dirs)}; {layout.describe()}")
            before_init = time.time()
            compiled_at = []

            def compile_chunk(abstract_state):
                set_up["init"] = time.time() - before_init  # the restore, or the init program's trace and lowering
                _say(f"compiling the training program ({runlog.count(num_agents, 'agent')}; tens of seconds on a "
                     "CPU, a minute or two for a large MJX task)")
                compiled = parallel.compile_chunk(layout, jax.vmap(trainer.train_chunk),
                                                  parallel.abstract_placed(layout, abstract_state))
                compiled_at.append(time.time())
                return compiled

            start_state = _start_states(trainer, configs, resume_dirs, layout, compile_chunk)
            set_up["init"] += time.time() - compiled_at[0]  # waiting for the init's compile, its run, the stacking
            _prepare_dirs(configs, resume_dirs, run_dirs, start_state.iteration)
        except BaseException as e:
            for lock, resume_dir in zip(locks, resume_dirs, strict=True):
                lock.abandon(discard=resume_dir is None)  # a new run's directory goes back to holding nothing
            if OutOfMemory.matches(e):
                raise OutOfMemory(e) from None
            raise
        try:
            timing = _report_start(start, set_up, start_state, configs)
            return _train(trainer, configs, run_dirs, layout, start_state.state, start_state.iteration,
                          start_state.alongside, timing, stop, deadline)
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


class _StartTiming(NamedTuple):
    """A start's seconds before training (`compile_s`), its parts on the main thread (summing to it), and XLA's
    compile of the init program on its own thread alongside them."""

    compile_s: float
    compile_parts_s: dict
    init_xla_s: float


def _report_start(start: float, set_up: dict, start_state: _Start, configs: list[Config]) -> _StartTiming:
    """What the start since `start` spent where, said in the log's "compiled in" line: the task, then the resume's
    restore or the init program's trace, wait and run (`set_up`), the training program's own trace (or the read
    of its kept trace) and XLA's compile (or the compilation cache's read); "other" is the rest (checks, locks,
    the run directories' config files). XLA's compile of the init program, on a thread of its own meanwhile, is
    said beside them."""
    compiled: compiling.Compiled = start_state.alongside
    compile_s = time.time() - start
    parts = {**set_up, "trace": compiled.trace_s, "xla": compiled.xla_s}
    parts["other"] = compile_s - sum(parts.values())
    alongside = (f"; the init program's XLA compile {start_state.init_xla_s:.1f}s alongside"
                 if start_state.init_xla_s else "")
    lead = configs[0]
    _say(f"compiled in {compile_s:.1f}s (task {parts['task']:.1f}s, init {parts['init']:.1f}s, tracing "
         f"{parts['trace']:.1f}s, XLA {parts['xla']:.1f}s, other {parts['other']:.1f}s{alongside}); "
         f"{lead.num_iterations} iterations of {lead.batch_size} steps x "
         f"{runlog.count(sum(c.seeds for c in configs), 'agent')}")
    return _StartTiming(compile_s, {name: round(seconds, 2) for name, seconds in parts.items()},
                        round(start_state.init_xla_s, 2))


def _train(trainer: Trainer, configs: list[Config], run_dirs: list[str], layout, state, done_iterations: int,
           compiled: compiling.Compiled, timing: _StartTiming, stop: _StopOnSignal,
           deadline: float | None) -> list[dict]:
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
        return tree if len(members) == 1 else _on_host(tree)

    def save(iteration: int, savers: list[_Member]) -> None:
        if not savers:  # every run of the program has stopped: nothing to save, nothing to report
            return
        saved = time.time()
        whole = shared(state)
        for m in savers:
            m.saver.save(iteration, m.take(whole), checkpoint.describe(m.config, *sizes, iteration))
        _say(f"checkpoint {iteration} saved in {time.time() - saved:.2f}s "
             f"({sum(checkpoint.size_bytes(m.run_dir, iteration) for m in savers) / 2**20:.1f} MiB)")

    def evaluate(iteration: int, final: dict | None = None) -> None:
        """Evaluate each run's state at `iteration` (`final`: the final evaluation's results by run directory, done
        already) and record it into the run's evaluations."""
        evaluated = None if final else shared(_evaluated(state))
        whole = shared(state)
        for m in members:
            result = final[m.run_dir] if final else evaluate_final(trainer, m.config, m.take(evaluated))
            if m.evaluations is not None:
                better = m.evaluations.record(iteration, result, m.take(whole),
                                              checkpoint.describe(m.config, *sizes, iteration))
                _say(f"evaluation at iteration {iteration}: return {result['eval_mean_return']:.2f} +- "
                     f"{result['eval_std_return']:.2f} over {m.config.seeds} seed{'s' * (m.config.seeds > 1)}"
                     + (f", the best so far (kept in {os.path.join(m.run_dir, runlog.BEST_DIR)})" if better else ""))

    def interrupted(iteration: int) -> RunInterrupted:
        return RunInterrupted(stop.signal_name, iteration, [m.run_dir for m in members])

    steps_per_env = lead.num_iterations * lead.unroll_length
    if steps_per_env < lead.episode_length:
        _say(f"warning: each env takes {steps_per_env} steps in this run, fewer than the {lead.episode_length}-step "
             "time limit, so only episodes that terminate early end; the progress line shows the return of the "
             "episodes in progress until one does")
    progress = runlog.Progress(lead.num_iterations * lead.batch_size, lead.progress and jax.process_index() == 0,
                               done_iterations * lead.batch_size)
    evaluating = any(m.config.eval_episodes for m in members)
    # The evaluations' programs compile on this thread pool while the chunks train: on a GPU the host waits then.
    evaluation_pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="evaluation-compile")
    train_start = time.time()
    trained = False
    try:
        if _stopping(stop):
            if any(done_iterations not in checkpoint.saved_iterations(d) for d in run_dirs):
                save(done_iterations, members)
            raise interrupted(done_iterations)
        per_chunk = lead.iterations_per_chunk
        for c in range(done_iterations // per_chunk, lead.num_chunks):
            state, metrics = chunk(state)
            if evaluating and c == done_iterations // per_chunk:  # traced here while the device runs the chunk
                _compile_evaluations(evaluation_pool, trainer, members, state)
            metrics = parallel.to_host(metrics)
            iteration = (c + 1) * per_chunk
            elapsed = time.time() - train_start
            for m in members:
                chunk_rows = runlog.metric_rows(m.take(metrics), c * per_chunk, m.config.seed)
                for row in chunk_rows:
                    row["wall_s"] = round(elapsed, 3)
                m.writer.write(chunk_rows)
                m.rows.extend(chunk_rows)
            failures = {m: _non_finite(m.take(metrics), c * per_chunk, m.config.seed, m.run_dir) for m in members}
            failed = [m for m in members if failures[m]]
            if failed:
                healthy = [m for m in members if m not in failed]
                save(iteration, healthy)  # their agents are fine: they can go on from here without the failed run
                raise NonFiniteError(failures[failed[0]] + (
                    f" The other runs of its program ({', '.join(m.run_dir for m in healthy)}) were finite and saved "
                    f"iteration {iteration}." if healthy else ""), failed[0].run_dir)
            last = iteration == lead.num_iterations
            if deadline is not None and time.time() > deadline and not stop.signal_name:
                stop.signal_name = "the deadline"
            stopping = _stopping(stop)
            if last or stopping or (lead.checkpoint_every and iteration % lead.checkpoint_every == 0):
                save(iteration, members)
            if lead.eval_every and iteration % lead.eval_every == 0 and not (last or stopping):
                evaluate(iteration)  # the last iteration's is the final evaluation, below
            steps = iteration * lead.batch_size
            recent = list(runlog.final_returns(members[0].rows, last=3).values())
            running = [row["return_in_progress"] for row in members[0].rows[-members[0].config.seeds:]]
            progress.update(steps, (steps - done_iterations * lead.batch_size) / elapsed,
                            float(np.mean(recent)) if recent else None, elapsed, float(np.mean(running)))
            if stopping and not last:
                raise interrupted(iteration)
        trained = True
    except (OSError, rundir.RunDirError) as e:
        raise _write_failed(e, run_dirs) from None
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
    final = shared(_evaluated(state)) if evaluating else None
    finals = {}
    for m in members:
        if m.config.eval_episodes:
            evaluated = time.time()
            finals[m.run_dir] = {**evaluate_final(trainer, m.config, m.take(final)),
                                 "eval_s": round(time.time() - evaluated, 2)}
    if lead.eval_every:
        try:
            evaluate(lead.num_iterations, finals)
        except (OSError, rundir.RunDirError) as e:
            raise _write_failed(e, run_dirs) from None
        finally:
            for m in members:
                m.evaluations.close()
    for m in members:
        summary = _summary(m.config, m.run_dir, m.rows, timing, train_s, steps * m.config.seeds)
        summary["trained_from_iteration"] = done_iterations  # a resumed run's train_s and sps cover only this part
        if len(members) > 1:
            summary["program_sps"] = round(steps * num_agents / max(train_s, 1e-9), 1)
            summary["shared_program_with"] = [o.run_dir for o in members if o is not m]
        summary.update(finals.get(m.run_dir, {}))
        if jax.process_index() == 0:
            try:
                runlog.write_json(os.path.join(m.run_dir, "summary.json"), summary, indent=2)
                analysis.plot_run(m.rows, summary, os.path.join(m.run_dir, runlog.CURVE_FILE))
            except OSError as e:
                raise _write_failed(e, run_dirs) from None
        summaries.append(summary)
    return summaries


def _stopping(stop: _StopOnSignal) -> bool:
    """Whether the run stops here, one answer for every process: a signal that reaches one process only, or
    reaches it after the others have asked, stops them all at the same iteration (their collectives and saves would
    otherwise wait for each other)."""
    if distributed.any_process(bool(stop.signal_name)):
        stop.signal_name = stop.signal_name or "another process's stop"
        return True
    return False


def _write_failed(error: Exception, run_dirs: list[str]) -> WriteFailed:
    """WriteFailed for a refused write during training, naming each run's last good checkpoint."""
    what = str(error).rstrip(".") if isinstance(error, rundir.RunDirError) else (
        f"could not write {rundir.describe_os_error(error)}")
    kept = []
    for run_dir in run_dirs:
        try:
            steps = checkpoint.saved_iterations(run_dir)
        except Exception:  # a directory that cannot be read cannot name its checkpoints either
            steps = []
        kept.append(f"{run_dir}: iteration {steps[-1]}" if steps else f"{run_dir}: none")
    return WriteFailed(f"{what}; training stopped. Last good checkpoint: {'; '.join(kept)}.")


def _non_finite(metrics, first_iteration: int, first_seed: int, run_dir: str) -> str | None:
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


def _summary(config: Config, run_dir: str, rows: list[dict], timing: _StartTiming, train_s: float,
             steps: int) -> dict:
    return {
        "run_dir": run_dir,
        "task": config.task,
        "algo": config.algo,
        "seeds": config.seeds,
        "env_steps": config.num_iterations * config.batch_size,
        **runlog.return_summary(rows),
        "compile_s": round(timing.compile_s, 2),
        "compile_parts_s": timing.compile_parts_s,
        "init_xla_s": timing.init_xla_s,
        "train_s": round(train_s, 2),
        "sps": round(steps / max(train_s, 1e-9), 1),
        "device": str(jax.devices()[0]),
        "device_kind": jax.devices()[0].device_kind,
        "versions": runlog.package_versions(),
    }


def evaluate_final(trainer: Trainer, config: Config, state) -> dict:
    """Deterministic mpc episodes of every seed's final policy (vmapped over seeds) of the run `config`, from its
    agents' `_evaluated` part of the state."""
    from ppn_jax.evaluate import run_seeds

    results = run_seeds(trainer.env, trainer.network, **_evaluation_args(config, state))
    per_seed = results.returns.mean(axis=1)
    return {
        "eval_return_by_seed": {str(config.seed + k): float(v) for k, v in enumerate(per_seed)},
        "eval_mean_return": float(per_seed.mean()),
        "eval_std_return": float(per_seed.std()),
    }


def _evaluated(state):
    """The part of a (stacked) state that the final evaluation reads."""
    return state.replace(opt_state=None, return_stats=None, rollout=None, key=None, iteration=None)


def _evaluation_args(config: Config, state) -> dict:
    """`evaluate.run_seeds`' arguments for the final evaluation of the run `config` from its agents' `_evaluated`
    state, copied to the host where this process holds it whole (so that the log-std is read there, compiling no
    small program); a state spread over processes keeps its global arrays."""
    from ppn_jax.trainer import current_log_std

    state = _on_host(state)
    xp = np if _held_here(state.env_steps) else jnp
    return {"params": state.params["net"], "obs_stats": state.obs_stats if config.normalize_observations else None,
            "log_std": current_log_std(state, xp)[1], "obs_clip": state.hparams.obs_clip,
            "seeds": agent_seeds(config.seed + 10_000, config.seeds), "num_episodes": config.eval_episodes,
            "episode_length": config.episode_length, "deterministic": True}


def _compile_evaluations(pool: concurrent.futures.Executor, trainer: Trainer, members: list[_Member], state) -> None:
    """Begin the final evaluations' programs (`evaluate.compile_seeds_beside`) while training runs, for stand-ins
    of the runs' final states: arrays of ones of the shapes and dtypes of `state`'s evaluated part, taken and
    copied as `_train` takes the final state, so that the evaluation finds them under its own arguments."""
    from ppn_jax.evaluate import compile_seeds_beside

    part = _evaluated(state)
    if not all(_held_here(x) for x in jax.tree.leaves(part)):
        return  # spread over processes: compiled by every process at the end, as the evaluation's collectives need
    stand_in = jax.tree.map(lambda x: np.ones(x.shape, x.dtype), part)  # ones: the log-std schedule divides by one
    for m in members:
        if m.config.eval_episodes:
            compile_seeds_beside(pool, trainer.env, trainer.network, **_evaluation_args(m.config, m.take(stand_in)))
