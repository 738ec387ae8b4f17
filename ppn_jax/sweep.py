"""Sweeps: a list of runs (task, algorithm, depth, clipping, seeds ...), each with its seeds vmapped in one program,
resumable, so that a sweep can stop at a deadline and go on later, here or on another machine.

The spec's format: `ppn_jax.specs`.

With `ablation`, every finished run's final policies are also evaluated in each action-selection mode (sampling,
plan length d = the run's d_pi) and the result holds `ablation: {mode: {seed: mean return}}`; a run that finished
before its spec had `ablation` gets it on the next sweep, if its run directory is at hand.
A finished run (its result file exists) is skipped; an unfinished one resumes from its newest checkpoint (with the
env states it saved, so nothing is re-initialised); `--minutes` stops the sweep in time, saving a checkpoint. A run
that finished training (final checkpoint and summary.json) but whose result was never written, because the sweep was
killed in between (during the ablation, say), gets its result from its summary, without training or evaluating again;
so does one that finished training after the `--minutes` deadline, whose ablation the sweep leaves to the next one.
A run whose loss or parameters go non-finite fails alone (its directory gets a FAILED file); the runs that shared
its program save their state and go on without it, and the sweep exits with code 1, listing what failed. A spec of
the wrong shape, or edited so that a resumed run would train on other settings than its checkpoint's, ends the
sweep with one sentence and exit code 2 before anything trains.
Runs of one task that differ only in algorithm, depths, clipping or traced fields (PPO2, PPN d=1 and PPN d=2 of
the baseline comparison) train side by side in one compiled program: each keeps its own run directory and result,
and the program costs little more than its deepest run alone while the simulator is latency-bound. On an
accelerator, while one program trains, the next is compiled on a thread into JAX's persistent compilation cache
(`runner.compile_ahead`), so that its start reads it from there instead of compiling.
A run with `seed: S` (agents S, S + 1, ...) is named with `_seedS`: listed beside the same run from seed 0, it adds
seeds to it, and the analysis merges the two results into one row (`analysis.merge_seed_parts`).
"""

from __future__ import annotations

import json
import os
import sys
import time
from concurrent.futures import Future, ThreadPoolExecutor, wait
from typing import Any

import jax

from ppn_jax import checkpoint, rundir, runlog, specs
from ppn_jax.config import (
    PPN_DEFAULT_DEPTH,
    Config,
    ConfigError,
    to_dict,
)
from ppn_jax.errors import CommandParser
from ppn_jax.process import prepare_process
from ppn_jax.program import program_key


def result_path(spec: dict[str, Any], config: Config) -> str:
    return os.path.join(spec["results"], spec["name"], f"{config.run_name}.json")


def transition_ablation(run_dir: str, ablation: dict[str, Any]) -> dict[str, dict[str, float]]:
    """{mode: {seed: mean return}} of a run's final policies under each action-selection mode (sampling actions;
    plan length d = d_pi). 'trajectory' needs the transition model, so a 'baselines' network skips it."""
    from ppn_jax.evaluate import evaluate_agents
    from ppn_jax.policy import load_agents

    agents = load_agents(run_dir)
    depth = agents.config.depths[0]
    out = {}
    for mode in ablation["modes"]:
        if mode == "trajectory" and agents.network.transition is None:
            continue
        report = evaluate_agents(agents, mode, depth, ablation["episodes"], deterministic=False)
        out[mode] = report["mean_return_by_seed"]
    return out


def write_result(spec: dict[str, Any], config: Config, summary: dict[str, Any]) -> str:
    run_dir = runlog.run_path(config)
    rows = runlog.read_metrics(os.path.join(run_dir, "metrics.jsonl"))
    d_pi, d_v, d_r = config.depths
    result = {
        "task": config.task, "algo": config.algo, "depth": None if config.algo == "ppo2" else d_pi,
        "depths": {"d_pi": d_pi, "d_v": d_v, "d_r": d_r}, "clipping": config.clipping if config.algo == "ppn"
        else None, "network": config.network, "preset": spec.get("preset"), "num_envs": config.num_envs,
        "unroll_length": config.unroll_length,
        "options": specs.options(config, spec.get("preset"), spec.get("layout")), "seeds": config.seeds,
        "config": to_dict(config),
        "steps": summary["env_steps"],
        "final_return_by_seed": summary["final_return_by_seed"],
        "eval_return_by_seed": summary.get("eval_return_by_seed"),
        "curves": runlog.learning_curves(rows), "summary": summary,
    }
    if spec.get("ablation"):
        result["ablation"] = transition_ablation(run_dir, spec["ablation"])
    path = result_path(spec, config)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    runlog.write_json(path, result)
    return path


# Fields a finished result may differ in from its spec: where the run lives, what it shows while training, and
# how its program is laid out on devices (results equal up to float rounding).
UNCOMPARED_FIELDS = ("run_dir", "run_name", "progress", "tensorboard", "wandb", "compilation_cache", "keep_checkpoints",
                     "checkpoint_every", "eval_every", "parallel", "num_devices", "unroll_depth", "minibatch_gather")


def check_finished(spec: dict[str, Any], config: Config) -> None:
    """ConfigError where a finished run's result was trained on other settings than the spec now gives it (a
    result written before results recorded their config is taken as it is)."""
    path = result_path(spec, config)
    try:
        with open(path) as f:
            trained = json.load(f).get("config")
    except (OSError, json.JSONDecodeError) as e:
        raise ConfigError(f"sweep {spec['name']}: result file {path} cannot be read ({e}).") from None
    if trained is None:
        return
    if trained.get("algo") == "ppn" and trained.get("depth") is None:  # recorded before depth was resolved
        trained = {**trained, "depth": PPN_DEFAULT_DEPTH}
    for name, value in to_dict(config).items():
        if name in UNCOMPARED_FIELDS or name not in trained or trained[name] == value:
            continue
        raise ConfigError(f"sweep {spec['name']}: {config.run_name} finished with {name}={trained[name]!r}, but the "
                          f"spec now gives it {name}={value!r}; restore the spec, or remove {path} to train it "
                          "again.")


def has_final_checkpoint(config: Config) -> bool:
    return checkpoint.saved_iterations(runlog.run_path(config))[-1:] == [config.num_iterations]


def finished_summary(config: Config) -> dict[str, Any] | None:
    """The summary.json of a run that finished training to the config's length, or None (unfinished, or finished
    to a shorter length that the config now extends). Its final returns are read again from the run's log, the one
    place they are computed (`runlog.return_summary`)."""
    run_dir = runlog.run_path(config)
    path = os.path.join(run_dir, "summary.json")
    if not os.path.exists(path) or not has_final_checkpoint(config):
        return None
    with open(path) as f:
        summary = json.load(f)
    if summary["env_steps"] != config.num_iterations * config.batch_size:
        return None
    return {**summary, **runlog.return_summary(runlog.read_metrics(os.path.join(run_dir, "metrics.jsonl")))}


def add_missing_ablation(spec: dict[str, Any], config: Config) -> bool:
    """Give a finished run's result the spec's transition ablation if it has none (the spec gained its `ablation`
    after the run finished), where the run directory with its final checkpoint is at hand; True if added."""
    path = result_path(spec, config)
    with open(path) as f:
        result = json.load(f)
    if "ablation" in result:
        return False
    if not has_final_checkpoint(config):
        print(f"sweep {spec['name']}: {config.run_name} has no ablation and its final checkpoint is not in "
              f"{runlog.run_path(config)}, so none is added", file=sys.stderr)
        return False
    result["ablation"] = transition_ablation(runlog.run_path(config), spec["ablation"])
    runlog.write_json(path, result)
    return True


def program_groups(configs: list[Config], share_programs: bool = True) -> list[list[Config]]:
    """Runs in order of first appearance, gathered into groups that train in one compiled program: same static
    fields (`program.program_key`) and the same saved iteration (fresh runs count as 0)."""
    if not share_programs:
        return [[c] for c in configs]
    groups: dict[tuple, list[Config]] = {}
    for config in configs:
        saved = checkpoint.saved_iterations(runlog.run_path(config))
        groups.setdefault((program_key(config), saved[-1] if saved else 0), []).append(config)
    return list(groups.values())


FAILED_MARKER = "FAILED"


def run_sweep(spec: dict[str, Any], configs: list[Config], minutes: float | None = None) -> dict[str, str]:
    """Run every unfinished run, those that can share a program side by side (spec `share_programs`, default
    true); returns {run name: 'skipped' | 'finished' | 'stopped' | 'failed' | 'not started'}.

    A run whose loss or parameters go non-finite is marked failed (its directory gets a FAILED file with the reason,
    and later sweeps skip it until that file is removed); the other runs of its program resume without it."""
    from ppn_jax.errors import NonFiniteError, RunInterrupted
    from ppn_jax.runner import train_runs

    deadline = None if minutes is None else time.time() + 60 * minutes

    def past_deadline() -> bool:
        return deadline is not None and time.time() > deadline

    def finish(config: Config, summary: dict[str, Any]) -> str:
        # The ablation evaluates every mode from scratch (minutes on a big task); past the deadline it is left with
        # the result to the next sweep: the run directory holds what it needs.
        if spec.get("ablation") and past_deadline():
            print(f"sweep {spec['name']}: {config.run_name} is trained, but it finished training after the deadline; "
                  "its result and ablation are left to the next sweep", file=sys.stderr)
            return "stopped"
        write_result(spec, config, summary)
        return "finished"

    status: dict[str, str] = {}
    pending = []
    for config in configs:  # before anything trains: a finished run must still be what the spec describes
        if os.path.exists(result_path(spec, config)):
            check_finished(spec, config)
    for config in configs:
        marker = os.path.join(runlog.run_path(config), FAILED_MARKER)
        if os.path.exists(result_path(spec, config)):
            status[config.run_name] = "skipped"
            if spec.get("ablation") and add_missing_ablation(spec, config):
                print(f"sweep {spec['name']}: {config.run_name} was finished; added its ablation", file=sys.stderr)
        elif os.path.exists(marker):
            status[config.run_name] = "failed"
            print(f"sweep {spec['name']}: {config.run_name} failed before, skipped (see {marker})", file=sys.stderr)
        elif (summary := finished_summary(config)) is not None:
            print(f"sweep {spec['name']}: {config.run_name} had finished training; its result comes from its "
                  "summary.json", file=sys.stderr)
            status[config.run_name] = finish(config, summary)
        else:
            pending.append(config)
    for config in pending:  # a resumed run trains on its checkpoint's settings: the spec may not have moved them
        if checkpoint.saved_iterations(runlog.run_path(config)):
            run_dir = runlog.run_path(config)
            rundir.check_resume_changes(rundir.saved_config(run_dir), config, run_dir)
    ahead = ThreadPoolExecutor(1, thread_name_prefix="compile-ahead")
    compiling: dict[tuple[str, ...], Future] = {}  # programs compiling ahead, by their runs' names
    while pending and not past_deadline():
        groups = program_groups(pending, spec.get("share_programs", True))
        group = groups[0]
        if (group_names := tuple(c.run_name for c in group)) in compiling:
            # Waiting for it is never slower than compiling it again. Whatever went wrong there, this start
            # compiles it again and reports it.
            wait([compiling.pop(group_names)])
        callbacks = () if deadline is None else (lambda _: not past_deadline(),)
        if len(groups) > 1 and compiles_ahead(deadline) and not any(
                checkpoint.saved_iterations(runlog.run_path(c)) for c in groups[1]):
            callbacks = (begin_compile_ahead(ahead, compiling, groups[1]),)
        run_dirs = [runlog.run_path(c) for c in group]
        resume = [d if checkpoint.saved_iterations(d) else None for d in run_dirs]
        names = [f"{c.run_name} ({'resuming' if r else 'starting'})" for c, r in zip(group, resume, strict=True)]
        print(f"sweep {spec['name']}: {', '.join(names)}", file=sys.stderr)
        try:
            # A sweep run without a checkpoint starts again from scratch: whatever an attempt left there is its own.
            summaries = train_runs(group, resume, overwrite=True, callbacks=callbacks)
        except RunInterrupted as e:
            # Not e's per-run `train.py --resume` hint: resumed apart, runs that shared a program would compile twice.
            reason = "the --minutes deadline" if past_deadline() else e.reason
            print(f"sweep {spec['name']}: {', '.join(c.run_name for c in group)} stopped by {reason} after "
                  f"iteration {e.iteration}; checkpoints saved", file=sys.stderr)
            status.update({c.run_name: "stopped" for c in group})
            break
        except NonFiniteError as e:
            print(e, file=sys.stderr)
            with open(os.path.join(e.run_dir, FAILED_MARKER), "w") as f:
                f.write(f"{e}\n")
            failed = group[[os.path.abspath(d) for d in run_dirs].index(os.path.abspath(e.run_dir))]
            status[failed.run_name] = "failed"
            pending.remove(failed)
            continue
        for config, summary in zip(group, summaries, strict=True):
            status[config.run_name] = finish(config, summary)
            pending.remove(config)
    ahead.shutdown(cancel_futures=True)  # a compile in flight is waited for, a minute at most
    return {c.run_name: status.get(c.run_name, "not started") for c in configs}


def begin_compile_ahead(pool: ThreadPoolExecutor, compiling: dict, group: list[Config]):
    """A training callback that, at the first chunk's end (the program's own compile done), begins compiling
    `group`'s program ahead on `pool`, into `compiling` by its runs' names."""
    from ppn_jax.runner import compile_ahead

    names = tuple(c.run_name for c in group)

    def begin(_chunk_end) -> None:
        if names not in compiling:  # called for every run at every chunk's end: once is enough
            compiling[names] = pool.submit(compile_ahead, group)

    return begin


def compiles_ahead(deadline: float | None) -> bool:
    """Whether a sweep compiles its next program while one trains: on an accelerator of a one-process sweep
    without a deadline (a CPU's cores are the training's own, and a stop at a deadline would wait for the compile)."""
    return deadline is None and jax.default_backend() != "cpu" and jax.process_count() == 1


def main(argv: list[str] | None = None) -> int:
    prepare_process()
    parser = CommandParser(prog="python -m ppn_jax.sweep", description="Run or continue a sweep.")
    parser.add_argument("spec")
    parser.add_argument("--minutes", type=float, default=None, help="stop (with a checkpoint) after this long")
    parser.add_argument("--only", nargs="+", default=None,
                        help="run only these run names, in this order (runs that share a program train with the "
                        "first of them)")
    parser.add_argument("--results", default=None, metavar="DIR",
                        help="write results under DIR/<sweep>/ instead of the spec's results folder")
    parser.add_argument("--runs_dir", default=None, metavar="DIR",
                        help="keep run directories under DIR/<sweep>/ instead of the spec's runs_dir")
    args = parser.parse_args(argv)
    try:
        spec, configs = specs.load_spec(args.spec, args.results, args.runs_dir)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.only:
        unknown = sorted(set(args.only) - {c.run_name for c in configs})
        if unknown:
            print(f"error: run {unknown[0]} is not in {args.spec}.", file=sys.stderr)
            return 2
        by_name = {c.run_name: c for c in configs}
        configs = [by_name[name] for name in dict.fromkeys(args.only)]  # in the order given: a deadline cuts the last
    from ppn_jax.errors import OutOfMemory

    try:
        status = run_sweep(spec, configs, args.minutes)
    except (ConfigError, checkpoint.CheckpointError, rundir.RunDirError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except OutOfMemory as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    for name, state in status.items():
        print(f"{name:<40} {state}")
    unfinished = [name for name, state in status.items() if state in ("stopped", "not started")]
    if unfinished:
        folders = "".join(f" --{k} {v}" for k, v in (("results", args.results), ("runs_dir", args.runs_dir)) if v)
        print(f"to continue (stopped runs resume from their checkpoints): python -m ppn_jax.sweep {args.spec}"
              f"{folders} --only {' '.join(unfinished)}", file=sys.stderr)
    failed = [name for name, state in status.items() if state == "failed"]
    if failed:
        print(f"failed: {', '.join(failed)} (each run directory's {FAILED_MARKER} file says why; remove it to try "
              "the run again)", file=sys.stderr)
        return 1
    return 0

def entry() -> None:
    """The `ppn-sweep` command (and `python -m ppn_jax.sweep`)."""
    checkpoint.exit_command(main())


if __name__ == "__main__":
    entry()
