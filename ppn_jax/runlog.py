"""Host side of a run: the run directory, metrics files, TensorBoard and the progress line. Never traced."""

from __future__ import annotations

import contextlib
import hashlib
import importlib.metadata
import json
import math
import os
import sys
import time
from typing import Any, NamedTuple

import numpy as np

from ppn_jax import tasks
from ppn_jax.config import Config, save_yaml, to_dict
from ppn_jax.files import write_atomically
from ppn_jax.rundir import CONFIG_FILE, RunDirError

CURVE_FILE = "learning_curve.png"
METRICS_PLOT_FILE = "metrics.png"  # every metric logged, by iteration

# Names of the loss metrics in the metrics file.
LOSS_NAMES = {"total": "loss", "policy": "policy_loss", "value": "value_loss", "reward": "reward_loss"}


def run_path(config: Config) -> str:
    """The directory a run that starts from scratch trains into: run_dir/run_name (default: task_algo_time)."""
    name = config.run_name or f"{tasks.slug(config.task)}_{config.algo}_{time.strftime('%Y%m%d-%H%M%S')}"
    return os.path.join(config.run_dir, name)


# The packages behind a run's numbers, as their distributions are named (missing ones are left out).
VERSIONED_PACKAGES = ("ppn_jax", "jax", "jaxlib", "mujoco", "mujoco-mjx", "brax", "flax", "optax", "orbax-checkpoint",
                      "gymnasium", "playground")


def package_versions(names: tuple[str, ...] = VERSIONED_PACKAGES) -> dict[str, str]:
    """{distribution: installed version} of those of `names` that are installed."""
    found = {}
    for name in names:
        with contextlib.suppress(importlib.metadata.PackageNotFoundError):
            found[name] = importlib.metadata.version(name)
    return found


def strict(value: Any) -> Any:
    """A JSON-able value with every non-finite float (NaN, inf) as None, in lists and dicts too: the files we write
    are strict JSON, which rejects bare NaN and Infinity."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict(v) for v in value]
    return value


def _plain(x: np.ndarray) -> Any:
    return strict(x.tolist())


def metric_rows(metrics, first_iteration: int, first_seed: int) -> list[dict[str, Any]]:
    """Flatten a chunk's IterationMetrics (leaves [seeds, C, ...] on the host) into one dict per (iteration, seed).

    Per-depth metrics become lists indexed by depth. An iteration in which no episode finished reports null for
    the episode return and length.
    """
    loss = metrics.loss._asdict()
    fields = {LOSS_NAMES.get(k, k): np.asarray(v) for k, v in loss.items()}
    for name in ("grad_norm", "explained_variance", "learning_rate", "policy_std", "episode_return",
                 "episode_length", "episodes", "return_in_progress", "env_steps", "finite"):
        fields[name] = np.asarray(getattr(metrics, name))
    num_seeds, num_iterations = fields["env_steps"].shape
    rows = []
    for i in range(num_iterations):
        for k in range(num_seeds):
            row = {"iteration": first_iteration + i + 1, "seed": first_seed + k}
            row.update({name: _plain(values[k, i]) for name, values in fields.items()})
            if row["episodes"] == 0:
                row["episode_return"] = row["episode_length"] = None
            rows.append(row)
    return rows


def seed_statistics(rows: list[dict[str, Any]]) -> list[tuple[int, dict[str, float]]]:
    """Per iteration of metrics `rows` (one per iteration and seed): (env steps, {'metric/mean' | '/std' | '/min' |
    '/max': value over the seeds}), for loggers that draw one curve per statistic."""
    out = []
    for iteration in sorted({row["iteration"] for row in rows}):
        seeds = [row for row in rows if row["iteration"] == iteration]
        scalars = {}
        for name in seeds[0]:
            values = [row[name] for row in seeds if isinstance(row[name], (int, float))
                      and not isinstance(row[name], bool)]
            if name in ("iteration", "seed", "env_steps") or not values:
                continue
            for statistic, reduce in (("mean", np.mean), ("std", np.std), ("min", np.min), ("max", np.max)):
                scalars[f"{name}/{statistic}"] = float(reduce(values))
        out.append((int(seeds[0]["env_steps"]), scalars))
    return out


class MetricsWriter:
    """Appends one JSON line per (iteration, seed) to metrics.jsonl; each line is written whole and flushed, so an
    interrupted run leaves a file whose every complete line parses. With `config.tensorboard` or `config.wandb`,
    the statistics over seeds also go to TensorBoard or Weights & Biases."""

    def __init__(self, run_dir: str, config: Config, primary: bool = True):
        """primary: False on every process but the first of a multi-host run, which then writes nothing."""
        self.path = os.path.join(run_dir, "metrics.jsonl")
        self._file = open(self.path, "a") if primary else None  # noqa: SIM115 (open for the run, closed in close())
        self._tb = self._wandb = None
        if config.tensorboard and primary:
            from tensorboardX import SummaryWriter

            self._tb = SummaryWriter(os.path.join(run_dir, "tensorboard"))
        if config.wandb and primary:
            self._wandb = _wandb_run(run_dir, config)

    def write(self, rows: list[dict[str, Any]]) -> None:
        if self._file is None:
            return
        try:
            self._file.write("".join(json.dumps(row, allow_nan=False) + "\n" for row in rows))
            self._file.flush()
        except OSError as e:  # a full disk's error names no file: name ours
            raise OSError(e.errno, e.strerror, e.filename or self.path) from None
        if self._tb is None and self._wandb is None:
            return
        for env_steps, scalars in seed_statistics(rows):
            if self._tb is not None:
                for name, value in scalars.items():
                    self._tb.add_scalar(name, value, env_steps)
            if self._wandb is not None:
                self._wandb.log({**scalars, "env_steps": env_steps}, step=env_steps)
        if self._tb is not None:
            self._tb.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
        if self._tb is not None:
            self._tb.close()
        if self._wandb is not None:
            self._wandb.finish()


def _wandb_run(run_dir: str, config: Config):
    """A Weights & Biases run for `run_dir`, its files inside it; a resumed run continues the same W&B run (its id
    comes from the directory's path)."""
    import wandb

    path = os.path.realpath(run_dir)
    run_id = f"{os.path.basename(path)[:48]}-{hashlib.sha1(path.encode()).hexdigest()[:12]}"
    return wandb.init(project=config.wandb, name=os.path.basename(path), id=run_id, resume="allow", dir=run_dir,
                      config=to_dict(config), reinit="create_new",
                      settings=wandb.Settings(console="off", quiet=True))  # our console stays ours


class MetricsError(RunDirError):
    """A metrics file with a damaged line before its last (one sentence)."""


def read_metrics(path: str) -> list[dict[str, Any]]:
    """Every row of a metrics file. A torn last line (no newline after it: a write cut short by a crash) is dropped
    with a warning naming it, and a resume's `truncate_metrics` rewrites the file without it; a line that does not
    parse anywhere else is a MetricsError naming it."""
    with open(path) as f:
        lines = f.read().split("\n")
    rows = []
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            if number == len(lines):
                print(f"warning: {path}: line {number} is incomplete (a write cut short); it is dropped",
                      file=sys.stderr)
                continue
            raise MetricsError(f"{path}: line {number} is not a JSON row; restore the file, or remove the line "
                               "to read the run without it.") from None
    return rows


def write_json(path: str, obj: Any, indent: int | None = None) -> None:
    """Write a strict JSON file (non-finite numbers as null) that is whole or absent, even if the process dies
    mid-write (a sweep reads it to decide what is finished)."""
    write_atomically(path, json.dumps(strict(obj), indent=indent, allow_nan=False))


def truncate_metrics(run_dir: str, iterations: int, name: str = "metrics.jsonl") -> None:
    """Drop the rows of the run's metrics file `name` after `iterations` (written after the checkpoint a run resumes
    from); atomic replace."""
    path = os.path.join(run_dir, name)
    if not os.path.exists(path):
        return
    kept = [row for row in read_metrics(path) if row["iteration"] <= iterations]
    write_atomically(path, "".join(json.dumps(row, allow_nan=False) + "\n" for row in kept))


def final_returns(rows: list[dict[str, Any]], last: int = 10) -> dict[int, float | None]:
    """Per seed: the mean of the episode returns reported in the run's last `last` iterations, each iteration's mean
    counting once; where no episode ended in them, the returns of the last iteration that reported. A task whose
    episodes all last the time limit (halfcheetah, swimmer: 1000 steps, all environments ending together) reports
    only every ~31 iterations; counting back `last` reporting iterations there would average most of training.

    rows: metrics.jsonl rows (`iteration`, `seed`, `episode_return`, null where no episode ended)."""
    newest = max((row["iteration"] for row in rows), default=0)
    by_seed: dict[int, list[tuple[int, float]]] = {}
    for row in rows:
        if row.get("episode_return") is not None:
            by_seed.setdefault(row["seed"], []).append((row["iteration"], row["episode_return"]))
    out = {}
    for seed, reported in sorted(by_seed.items()):
        recent = [value for iteration, value in reported if iteration > newest - last] or [reported[-1][1]]
        out[seed] = float(np.mean(recent))
    return out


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


def return_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """A summary's final-return fields, from a run's metrics rows (see final_returns)."""
    returns = final_returns(rows)
    values = list(returns.values())
    return {
        "final_return_by_seed": {str(seed): value for seed, value in returns.items()},
        "mean_return": float(np.mean(values)) if values else None,
        "std_return": float(np.std(values)) if values else None,
    }


def count(number: int, noun: str) -> str:
    """'1 seed', '3 seeds'."""
    return f"{number:,} {noun}{'' if number == 1 else 's'}"


def duration(seconds: float) -> str:
    """A short human duration: '42s', '3m07s', '1h05m'."""
    seconds = max(0, round(seconds))
    if seconds < 60:
        return f"{seconds}s"
    if seconds < 3600:
        return f"{seconds // 60}m{seconds % 60:02d}s"
    return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"


class Progress:
    """One status line: steps per agent, throughput per agent, the recent mean return over seeds (or, until an
    episode ends, the return so far of the episodes in progress, labelled so), time so far and the time left.

    The time left assumes this command's pace so far (`start_steps`: where it began; a resumed run does not begin
    at 0)."""

    def __init__(self, total_steps: int, enabled: bool, start_steps: int = 0):
        self.total_steps = total_steps
        self.start_steps = start_steps
        self.enabled = enabled
        self.tty = sys.stderr.isatty()

    def line(self, env_steps: int, sps: float, recent_return: float | None, elapsed: float,
             in_progress: float | None = None) -> str:
        if recent_return is not None:
            ret = f"return {recent_return:9.2f}"
        elif in_progress is not None:
            ret = f"return {in_progress:9.2f} (episodes in progress)"
        else:
            ret = "return    n/a"
        done = env_steps - self.start_steps
        left = "n/a" if done <= 0 else duration((self.total_steps - env_steps) * elapsed / done)
        return (f"steps {env_steps:>10,d}/{self.total_steps:,d} ({100 * env_steps / self.total_steps:5.1f}%) | "
                f"{sps / 1e3:8.1f}K steps/s | {ret} | {duration(elapsed):>6} | ETA {left:>6}")

    def update(self, env_steps: int, sps: float, recent_return: float | None, elapsed: float,
               in_progress: float | None = None) -> None:
        """env_steps and sps: per agent."""
        if not self.enabled:
            return
        line = self.line(env_steps, sps, recent_return, elapsed, in_progress)
        if self.tty:
            sys.stderr.write("\r" + line)
        else:
            sys.stderr.write(line + "\n")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            sys.stderr.write("\n")


EVALUATIONS_FILE = "evaluations.jsonl"
BEST_DIR = "best"


class Evaluations:
    """A run's evaluations during training (`eval_every`): one row each in evaluations.jsonl, and the state of the
    best mean return so far in best/, a run directory of its own (config.yaml, one checkpoint)."""

    def __init__(self, config: Config, run_dir: str, primary: bool = True):
        self.config, self.run_dir, self.path = config, run_dir, os.path.join(run_dir, EVALUATIONS_FILE)
        self.primary = primary  # the process that writes the files (all of them save the checkpoint)
        rows = read_metrics(self.path) if os.path.exists(self.path) else []
        self.best = max((row["eval_mean_return"] for row in rows), default=-np.inf)
        self.saver = None

    def record(self, iteration: int, result: dict, state, meta: dict) -> bool:
        """Log one evaluation (`evaluate_final`'s result) of the state at `iteration`; keep the state in best/ if
        its mean return beats every earlier one. Returns whether it did."""
        row = {"iteration": iteration, "env_steps": iteration * self.config.batch_size,
               **{k: result[k] for k in ("eval_mean_return", "eval_std_return", "eval_return_by_seed")}}
        if self.primary:
            with open(self.path, "a") as f:
                f.write(json.dumps(strict(row), allow_nan=False) + "\n")
        if not result["eval_mean_return"] > self.best:
            return False
        self.best = result["eval_mean_return"]
        best_dir = os.path.join(self.run_dir, BEST_DIR)
        if self.saver is None:
            from ppn_jax.checkpoint import Saver  # checkpoint loads orbax: only runs that evaluate need it here

            self.saver = Saver(best_dir, 1)
            if self.primary:
                save_yaml(self.config, os.path.join(best_dir, CONFIG_FILE))
        self.saver.save(iteration, state, meta)
        return True

    def close(self) -> None:
        if self.saver is not None:
            self.saver.close()


class StartTiming(NamedTuple):
    """A start's seconds before training (`compile_s`) and its parts by name (summing to it)."""

    compile_s: float
    compile_parts_s: dict


def run_summary(config: Config, run_dir: str, rows: list[dict], timing: StartTiming, train_s: float,
             steps: int) -> dict:
    import jax

    return {
        "run_dir": run_dir,
        "task": config.task,
        "algo": config.algo,
        "seeds": config.seeds,
        "env_steps": config.num_iterations * config.batch_size,
        **return_summary(rows),
        "compile_s": round(timing.compile_s, 2),
        "compile_parts_s": timing.compile_parts_s,
        "train_s": round(train_s, 2),
        "sps": round(steps / max(train_s, 1e-9), 1),
        "device": str(jax.devices()[0]),
        "device_kind": jax.devices()[0].device_kind,
        "versions": package_versions(),
    }
