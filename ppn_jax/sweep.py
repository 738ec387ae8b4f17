"""Sweeps: a list of runs (task, algorithm, depth, clipping, seeds ...), each with its seeds vmapped in one program,
resumable, so that a sweep can span many time-limited machine sessions.

`python -m ppn_jax.sweep SPEC.yaml [--minutes M] [--only NAME ...]`. A spec:

    name: baseline                 # results land in <results>/<name>/<run>.json
    results: results               # committed: final returns and learning curves per run
    runs_dir: runs/sweeps          # run directories with checkpoints (not committed)
    common: {total_steps: 1000000, seeds: 15, eval_episodes: 10}
    tasks: [hopper, walker2d]      # optional: every task x every variant
    variants: [{algo: ppo2}, {algo: ppn, depth: 1}, {algo: ppn, depth: 2}]
    runs: [{task: inverted_double_pendulum, algo: ppn, depth: 2, seeds: 5}]   # optional: explicit runs

A finished run (its result file exists) is skipped; an unfinished one resumes from its newest checkpoint (with the
env states it saved, so nothing is re-initialised); `--minutes` stops the sweep in time, saving a checkpoint.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import Any

import yaml

from ppn_jax import checkpoint, runlog
from ppn_jax.config import Config, ConfigError, from_dict, validate

SPEC_KEYS = ("name", "results", "runs_dir", "common", "tasks", "variants", "runs")


def run_name(config: Config) -> str:
    name = f"{config.task}_{config.algo}"
    if config.algo == "ppn":
        d_pi, d_v, d_r = config.depths
        name += f"_d{d_pi}" if d_pi == d_v == d_r else f"_dpi{d_pi}_dv{d_v}_dr{d_r}"
        if config.clipping != "grounded":
            name += f"_{config.clipping}"
    if config.network != "ppn":
        name += f"_{config.network}"
    return name


def load_spec(path: str) -> tuple[dict[str, Any], list[Config]]:
    """The spec and its validated run configs (ConfigError with one sentence for anything wrong)."""
    try:
        with open(path) as f:
            spec = yaml.safe_load(f) or {}
    except FileNotFoundError:
        raise ConfigError(f"sweep spec {path} does not exist.") from None
    except yaml.YAMLError as e:
        raise ConfigError(f"sweep spec {path} does not parse as YAML ({str(e).splitlines()[0]}).") from None
    unknown = sorted(set(spec) - set(SPEC_KEYS))
    if unknown:
        raise ConfigError(f"unknown sweep spec key '{unknown[0]}'; accepted keys: {', '.join(SPEC_KEYS)}.")
    spec.setdefault("name", os.path.splitext(os.path.basename(path))[0])
    spec.setdefault("results", "results")
    spec.setdefault("runs_dir", os.path.join("runs", "sweeps"))
    common = spec.get("common") or {}
    entries = [{"task": t, **v} for t in spec.get("tasks") or [] for v in spec.get("variants") or [{}]]
    entries += spec.get("runs") or []
    if not entries:
        raise ConfigError(f"sweep spec {path} names no runs (give tasks and variants, or runs).")
    configs = []
    for entry in entries:
        config = validate(from_dict({**common, **entry}))
        configs.append(config.replace(run_dir=os.path.join(spec["runs_dir"], spec["name"]),
                                      run_name=run_name(config), progress=False))
    names = [c.run_name for c in configs]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ConfigError(f"sweep spec {path} lists run {duplicates[0]} twice.")
    return spec, configs


def result_path(spec: dict[str, Any], config: Config) -> str:
    return os.path.join(spec["results"], spec["name"], f"{config.run_name}.json")


def learning_curves(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per seed, (env steps, return) of every iteration in which episodes finished."""
    curves: dict[str, dict[str, list]] = {}
    for row in rows:
        if row.get("episode_return") is None:
            continue
        curve = curves.setdefault(str(row["seed"]), {"env_steps": [], "episode_return": []})
        curve["env_steps"].append(row["env_steps"])
        curve["episode_return"].append(row["episode_return"])
    return curves


def write_result(spec: dict[str, Any], config: Config, summary: dict[str, Any]) -> str:
    run_dir = os.path.join(config.run_dir, config.run_name)
    rows = runlog.read_metrics(os.path.join(run_dir, "metrics.jsonl"))
    d_pi, d_v, d_r = config.depths
    result = {
        "task": config.task, "algo": config.algo, "depth": None if config.algo == "ppo2" else d_pi,
        "depths": {"d_pi": d_pi, "d_v": d_v, "d_r": d_r}, "clipping": config.clipping if config.algo == "ppn"
        else None, "network": config.network, "seeds": config.seeds, "steps": summary["env_steps"],
        "final_return_by_seed": summary["final_return_by_seed"],
        "eval_return_by_seed": summary.get("eval_return_by_seed"),
        "curves": learning_curves(rows), "summary": summary,
    }
    path = result_path(spec, config)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(result, f)
    os.replace(tmp, path)
    return path


def run_sweep(spec: dict[str, Any], configs: list[Config], minutes: float | None = None) -> dict[str, str]:
    """Run every unfinished run in order; returns {run name: 'skipped' | 'finished' | 'stopped'}."""
    from ppn_jax.runner import RunInterrupted, train_run

    deadline = None if minutes is None else time.time() + 60 * minutes
    status: dict[str, str] = {}
    for config in configs:
        if os.path.exists(result_path(spec, config)):
            status[config.run_name] = "skipped"
            continue
        if deadline is not None and time.time() > deadline:
            status[config.run_name] = "not started"
            continue
        run_dir = os.path.join(config.run_dir, config.run_name)
        resume = checkpoint.saved_iterations(run_dir) != []
        print(f"sweep {spec['name']}: {'resuming' if resume else 'starting'} {config.run_name}", file=sys.stderr)
        try:
            summary = train_run(config, run_dir if resume else None, deadline=deadline)
        except RunInterrupted as e:
            print(e, file=sys.stderr)
            status[config.run_name] = "stopped"
            break
        write_result(spec, config, summary)
        status[config.run_name] = "finished"
    for config in configs:
        status.setdefault(config.run_name, "not started")
    return status


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ppn_jax.sweep", description="Run or continue a sweep.")
    parser.add_argument("spec")
    parser.add_argument("--minutes", type=float, default=None, help="stop (with a checkpoint) after this long")
    parser.add_argument("--only", nargs="+", default=None, help="run only these run names")
    args = parser.parse_args(argv)
    try:
        spec, configs = load_spec(args.spec)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.only:
        unknown = sorted(set(args.only) - {c.run_name for c in configs})
        if unknown:
            print(f"error: run {unknown[0]} is not in {args.spec}.", file=sys.stderr)
            return 2
        configs = [c for c in configs if c.run_name in args.only]
    checkpoint.quiet_logs()
    status = run_sweep(spec, configs, args.minutes)
    for name, state in status.items():
        print(f"{name:<40} {state}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
