"""Figures: a run's learning curve and every metric it logged, and an experiment's learning curves by task."""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import numpy as np

from ppn_jax import runlog

BOOKKEEPING = ("iteration", "seed", "env_steps", "wall_s", "finite")  # metrics.jsonl's columns that are not measures


def mean_curve(result: dict[str, Any], points: int = 100) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grid (env steps) and the mean and std over seeds of the learning curves interpolated onto it, each [points].

    The grid starts where every seed has logged an episode: interpolation would draw that first return flat back to
    step 0 (a swimmer episode lasts 1000 steps, so its first point lies at 64K).
    """
    logged = [c for c in result["curves"].values() if c["env_steps"]]
    grid = np.linspace(max(c["env_steps"][0] for c in logged), result["steps"], points)
    stacked = np.stack([np.interp(grid, c["env_steps"], c["episode_return"]) for c in logged])
    return grid, stacked.mean(axis=0), stacked.std(axis=0)


def write_run_figures(run_dir: str, rows: list[dict[str, Any]], summary: dict[str, Any]) -> None:
    """A finished run's learning_curve.png (with its evaluations.jsonl, where it has one) and metrics.png."""
    evaluations = os.path.join(run_dir, runlog.EVALUATIONS_FILE)
    plot_run(rows, summary, os.path.join(run_dir, runlog.CURVE_FILE),
             runlog.read_metrics(evaluations) if os.path.exists(evaluations) else [])
    if rows:
        plot_metrics(rows, f"{summary['task']}, {summary['algo']}", os.path.join(run_dir, runlog.METRICS_PLOT_FILE))


def plot_run(rows: list[dict[str, Any]], summary: dict[str, Any], path: str,
             evaluations: list[dict[str, Any]] = ()) -> None:
    """A run's learning_curve.png: the training return's mean and one-std band over seeds against env steps, and the
    deterministic evaluations (mean and std over seeds) during training and at the end, where the run made them."""
    result = {"curves": runlog.learning_curves(rows), "steps": summary["env_steps"]}
    fig = _figure(figsize=(6, 4))
    ax = fig.subplots()
    if any(c["env_steps"] for c in result["curves"].values()):
        grid, mean, std = mean_curve(result)
        ax.plot(grid, mean, label=f"training return ({summary['seeds']} seeds)")
        ax.fill_between(grid, mean - std, mean + std, alpha=0.2)
    points = [(e["env_steps"], e["eval_mean_return"], e["eval_std_return"]) for e in evaluations]
    if summary.get("eval_mean_return") is not None and not any(p[0] == summary["env_steps"] for p in points):
        points.append((summary["env_steps"], summary["eval_mean_return"], summary["eval_std_return"]))
    if points:
        steps, means, stds = zip(*points, strict=True)
        ax.errorbar(steps, means, yerr=stds, fmt="o", capsize=4, label="deterministic evaluation")
    ax.set_title(f"{summary['task']}, {summary['algo']}")
    ax.set_xlabel("env steps per agent")
    ax.set_ylabel("return")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def plot_metrics(rows: list[dict[str, Any]], title: str, path: str) -> None:
    """A run's metrics.png: every number metrics.jsonl logs, one panel each, its mean over seeds against the
    iteration; a metric logged per depth (policy_loss, ...) draws one line per depth it is not zero at."""
    names = [k for k, v in rows[0].items() if k not in BOOKKEEPING and isinstance(v, (int, float, list))]
    iterations = sorted({row["iteration"] for row in rows})
    cols = 4
    fig = _figure(figsize=(4 * cols, 2.6 * -(-len(names) // cols)))
    axes = fig.subplots(-(-len(names) // cols), cols, squeeze=False)
    for ax, name in zip(axes.flat, names, strict=False):
        by_iteration = {i: [] for i in iterations}
        values = [(row["iteration"], np.atleast_1d(np.asarray(row[name], dtype=float)))
                  for row in rows if row.get(name) is not None]
        width = max((len(v) for _, v in values), default=1)  # a resume in a deeper shared program logs more depths
        for iteration, v in values:
            by_iteration[iteration].append(np.pad(v, (0, width - len(v))))
        logged = [i for i in iterations if by_iteration[i]]
        if logged:
            means = np.stack([np.mean(by_iteration[i], axis=0) for i in logged])  # [iterations, depths]
            drawn = [depth for depth in range(means.shape[1]) if means.shape[1] == 1 or np.any(means[:, depth])]
            for depth in drawn:
                ax.plot(logged, means[:, depth], label=f"depth {depth}" if means.shape[1] > 1 else None)
            if means.shape[1] > 1 and drawn:  # a metric zero at every depth (PPO2's reward loss) draws no line
                ax.legend(fontsize=6)
        ax.set_title(name, fontsize="small")
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(names):]:
        ax.axis("off")
    fig.suptitle(f"{title}: mean over seeds against the iteration")
    fig.tight_layout()
    fig.savefig(path, dpi=80)


def _figure(**options: Any) -> Any:
    """A matplotlib Figure outside pyplot: drawing and saving it neither switches the caller's backend (a
    notebook's inline plots) nor leaves a figure open in pyplot's state."""
    from matplotlib.figure import Figure

    return Figure(**options)


def plot_experiment(results: list[dict[str, Any]], path: str, label: Callable[[dict], str],
                    order: Callable[[str], Any]) -> None:
    """An experiment's figure: per task, each run's training return (mean and one-std band over seeds), the runs
    named by `label` and listed in the order `order` gives their labels."""
    import matplotlib

    tasks = sorted({r["task"] for r in results})
    cols = min(4, len(tasks))
    rows = -(-len(tasks) // cols)
    palette = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]  # one colour per variant across all panels
    labels = sorted({label(r) for r in results}, key=order)
    colour = {v: palette[i % len(palette)] for i, v in enumerate(labels)}
    fig = _figure(figsize=(4 * cols, 3 * rows))
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax, task in zip(axes.flat, tasks, strict=False):
        for r in sorted((r for r in results if r["task"] == task and r["curves"]), key=lambda r: order(label(r))):
            grid, mean, std = mean_curve(r)
            ax.plot(grid, mean, label=label(r), color=colour[label(r)])
            ax.fill_between(grid, mean - std, mean + std, alpha=0.2, color=colour[label(r)])
        ax.set_title(task, **({} if len(task) < 28 else {"fontsize": "small"}))  # gym/NAME-v4:variant is long
        ax.set_xlabel("env steps")
        ax.set_ylabel("return")
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(tasks):]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
