"""Tables, the paper's normal-fit CDF analysis and learning-curve plots from sweep results.

`python -m ppn_jax.analysis RESULTS_DIR [--out docs]` reads every run result (`RESULTS_DIR/<experiment>/<run>.json`,
written by `ppn_jax.sweep`) and writes:
- `RESULTS_DIR/summary.csv`: task, algo, depth, clipping, seeds, steps, mean_return, std_return (over seeds, of each
  seed's final training return: the mean raw return of the episodes of its last 10 iterations, see
  `runlog.final_returns`), and
  eval_mean_return, eval_std_return (deterministic evaluation of the final policy, where the run made one);
- `OUT/results_tables.md`: per experiment a table of mean +- std, and the CDF of a normal fitted to the seeds'
  final returns, read at the paper's returns (ant: 2, 20, 200, 2000; walker2d: 4, 40, 400, 4000);
  and, where results hold `ablation` (sweep specs with an `ablation` key), the transition ablation's table;
- per experiment with a PPO2 or PPN d=2 run, Welch's t-test of every other run of its task against them, in
  `OUT/results_tables.md` and in `OUT/results.md` between `<!-- comparison: EXPERIMENT -->` and
  `<!-- end comparison -->` markers;
- `OUT/figures/<experiment>.png`: learning curves, one panel per task, variants overlaid, mean and one-std band.
Standard deviations are over seeds with ddof = 0 (the normal fit's maximum-likelihood scale).
"""

from __future__ import annotations

import argparse
import csv
import glob
import json
import os
import re
import sys
import warnings
from typing import Any

import numpy as np

CDF_POINTS = {"ant": (2, 20, 200, 2000), "walker2d": (4, 40, 400, 4000)}
COLUMNS = ("task", "algo", "depth", "clipping", "seeds", "steps", "mean_return", "std_return", "eval_mean_return",
           "eval_std_return")


def load_results(folder: str) -> list[dict[str, Any]]:
    results = []
    for path in sorted(glob.glob(os.path.join(folder, "*", "*.json"))):
        with open(path) as f:
            result = json.load(f)
        result["experiment"] = os.path.basename(os.path.dirname(path))
        result["run"] = os.path.splitext(os.path.basename(path))[0]
        results.append(result)
    return results


OPTION_LABELS = {
    "alpha_v": lambda v: f"alpha_v={v:g}",
    "alpha_r": lambda v: f"alpha_r={v:g}",
    "depth_weighting": lambda v: "real state full weight",
    "encoder_model_gradients": lambda v: "no model gradients into the encoder",
    "reward_target": lambda v: "standardised reward target",
    "regression_loss": lambda v: f"{v} loss",
    "project_states": lambda v: "no projection",
}


def variant(result: dict[str, Any]) -> str:
    """A run's label: algorithm, depths, clipping scheme and the options it sets away from the defaults."""
    if result["algo"] == "ppo2":
        label = "PPO2" + (" (baselines net)" if result.get("network") == "baselines" else "")
    else:
        depths = result.get("depths") or {}
        d_pi, d_v, d_r = (depths.get(k, result["depth"]) for k in ("d_pi", "d_v", "d_r"))
        label = f"PPN d={d_pi}" if d_pi == d_v == d_r else f"PPN d_pi={d_pi} d_v={d_v} d_r={d_r}"
        label += {"ungrounded": " ungrounded", "none": " (value, reward unclipped)"}.get(result.get("clipping"), "")
    extras = [OPTION_LABELS[name](value) for name, value in (result.get("options") or {}).items()]
    return label + (f" ({', '.join(extras)})" if extras else "")


def variant_order(label: str) -> list:
    """Sort key for variant labels with their numbers as numbers (PPN d=2 before PPN d=10)."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", label)]


def by_variant(result: dict[str, Any]) -> list:
    return variant_order(variant(result))


def stats(values) -> tuple[float | None, float | None]:
    values = [v for v in (values or {}).values() if v is not None]
    if not values:
        return None, None
    return float(np.mean(values)), float(np.std(values))


def normal_cdf(values, points) -> list[float]:
    """P(return <= x) under a normal fitted (maximum likelihood) to the values."""
    from scipy import stats as sps

    mean, std = float(np.mean(values)), float(np.std(values))
    return [float(sps.norm.cdf(x, loc=mean, scale=max(std, 1e-12))) for x in points]


def summary_rows(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    rows = []
    for r in results:
        mean, std = stats(r["final_return_by_seed"])
        eval_mean, eval_std = stats(r.get("eval_return_by_seed"))
        rows.append({"task": r["task"], "algo": r["algo"], "depth": r["depth"], "clipping": r["clipping"],
                     "seeds": r["seeds"], "steps": r["steps"], "mean_return": mean, "std_return": std,
                     "eval_mean_return": eval_mean, "eval_std_return": eval_std, "experiment": r["experiment"],
                     "variant": variant(r)})
    return rows


def write_summary_csv(rows: list[dict[str, Any]], path: str) -> None:
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)


def _pm(mean, std) -> str:
    return "" if mean is None else f"{mean:.1f} +- {std:.1f}"


def _cell(row: dict[str, Any]) -> str:
    text = _pm(row["mean_return"], row["std_return"])
    if row["eval_mean_return"] is not None:
        text += f" (eval {_pm(row['eval_mean_return'], row['eval_std_return'])})"
    return text + f" [{row['seeds']} seeds]"


def tables_markdown(results: list[dict[str, Any]]) -> str:
    rows = summary_rows(results)
    out = []
    for experiment in sorted({r["experiment"] for r in rows}):
        chosen = [r for r in rows if r["experiment"] == experiment]
        variants = sorted({r["variant"] for r in chosen}, key=variant_order)
        out += [f"## {experiment}", "", "Final training return (mean +- std over seeds; eval: deterministic).", "",
                "| task | " + " | ".join(variants) + " |", "| --- |" + " --- |" * len(variants)]
        for task in sorted({r["task"] for r in chosen}):
            cells = []
            for v in variants:
                match = [r for r in chosen if r["task"] == task and r["variant"] == v]
                cells.append("; ".join(_cell(r) for r in match))
            out.append(f"| {task} | " + " | ".join(cells) + " |")
        out.append("")
        for task, points in CDF_POINTS.items():
            cdf_runs = [r for r in results if r["experiment"] == experiment and r["task"] == task]
            if not cdf_runs:
                continue
            out += [f"{task}: a normal fitted to the seeds' final returns, P(return <= x).", "",
                    "| variant | " + " | ".join(f"x = {x}" for x in points) + " |", "| --- |" + " --- |" * len(points)]
            for r in sorted(cdf_runs, key=by_variant):
                values = [v for v in r["final_return_by_seed"].values() if v is not None]
                out.append(f"| {variant(r)} | " + " | ".join(f"{p:.3f}" for p in normal_cdf(values, points)) + " |")
            out.append("")
        out += comparison_table([r for r in results if r["experiment"] == experiment])
        out += ablation_table([r for r in results if r["experiment"] == experiment and r.get("ablation")])
    return "\n".join(out)


BLOCK = re.compile(r"(<!-- comparison: (?P<experiment>[\w-]+)(?: vs (?P<controls>[\w-]+))? -->\n).*?"
                   r"(<!-- end comparison -->)", re.S)


def fill_report(path: str, results: list[dict[str, Any]]) -> bool:
    """Rewrite the computed tables in a hand-written report: between `<!-- comparison: EXPERIMENT -->` (or
    `<!-- comparison: EXPERIMENT vs OTHER -->`, controls from OTHER) and `<!-- end comparison -->` goes that
    experiment's comparison table. True if the file changed."""
    if not os.path.exists(path):
        return False
    with open(path) as f:
        text = f.read()

    def table(match):
        chosen = [r for r in results if r["experiment"] == match["experiment"]]
        controls = [r for r in results if r["experiment"] == match["controls"]] if match["controls"] else None
        return match[1] + "\n".join(comparison_table(chosen, controls)) + match[4]

    filled = BLOCK.sub(table, text)
    if filled != text:
        with open(path, "w") as f:
            f.write(filled)
    return filled != text


def welch_p(a, b) -> float | None:
    """Two-sided p-value of Welch's t-test (unequal variances) between two sets of final returns."""
    from scipy import stats as sps

    a, b = [v for v in a if v is not None], [v for v in b if v is not None]
    if len(a) < 2 or len(b) < 2 or np.ptp(a) + np.ptp(b) <= 1e-9 * max(1.0, abs(np.mean(a)), abs(np.mean(b))):
        return None  # two constant sets (a tie at a task's cap, say): the test is undefined
    with warnings.catch_warnings():  # scipy's precision note on near-constant sets (runs at a cap): p stays exact
        warnings.simplefilter("ignore", RuntimeWarning)
        return float(sps.ttest_ind(a, b, equal_var=False).pvalue)


CONTROLS = ("PPO2", "PPN d=2")  # the variants every other run of its experiment and task is tested against


def comparison_table(results: list[dict[str, Any]], control_results: list[dict[str, Any]] | None = None) -> list[str]:
    """Per task and run: final training return and Welch's p against each control run of the same task (PPO2 and
    PPN d=2) among `control_results` (default: `results` themselves, one experiment's runs)."""
    out = []
    pool = results if control_results is None else control_results
    for task in sorted({r["task"] for r in results}):
        runs = sorted((r for r in results if r["task"] == task), key=by_variant)
        controls = {c: r for c in CONTROLS for r in pool if r["task"] == task and variant(r) == c}
        if not controls or len(runs) < 2:
            continue
        if not out:
            where = "the experiment's controls" if control_results is None else (
                f"the controls of the {pool[0]['experiment']} experiment")
            out = [f"Welch's t-test of the seeds' final training returns against {where} (two-sided p).", "",
                   "| task | variant | return | " + " | ".join(f"p vs {c} [{r['seeds']}]" for c, r in controls.items())
                   + " |", "| --- | --- | --- |" + " --- |" * len(controls)]
        for r in runs:
            values = list(r["final_return_by_seed"].values())
            cells = []
            for control in controls.values():
                p = None if control is r else welch_p(values, list(control["final_return_by_seed"].values()))
                cells.append("" if p is None else f"{p:.3f}")
            out.append(f"| {task} | {variant(r)} | {_pm(*stats(r['final_return_by_seed']))} [{r['seeds']}] | "
                       + " | ".join(cells) + " |")
    return out + [""] if out else []


def ablation_table(results: list[dict[str, Any]]) -> list[str]:
    """The transition ablation: per run, mean +- std over seeds of the return under each action-selection mode."""
    if not results:
        return []
    modes = [m for m in ("mpc", "trajectory", "repeat") if any(m in r["ablation"] for r in results)]
    out = ["Transition ablation: return (sampled actions, plan length d = d_pi) by action selection.", "",
           "| task | variant | " + " | ".join(modes) + " |", "| --- | --- |" + " --- |" * len(modes)]
    for r in sorted(results, key=lambda r: (r["task"], by_variant(r))):
        cells = [_pm(*stats(r["ablation"][m])) if m in r["ablation"] else "" for m in modes]
        out.append(f"| {r['task']} | {variant(r)} | " + " | ".join(cells) + " |")
    return out + [""]


def mean_curve(result: dict[str, Any], points: int = 100) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grid (env steps) and the mean and std over seeds of the learning curves interpolated onto it, each [points].

    The grid starts where every seed has logged an episode: interpolation would draw that first return flat back to
    step 0 (a swimmer episode lasts 1000 steps, so its first point lies at 64K).
    """
    logged = [c for c in result["curves"].values() if c["env_steps"]]
    grid = np.linspace(max(c["env_steps"][0] for c in logged), result["steps"], points)
    stacked = np.stack([np.interp(grid, c["env_steps"], c["episode_return"]) for c in logged])
    return grid, stacked.mean(axis=0), stacked.std(axis=0)


def plot_experiment(results: list[dict[str, Any]], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = sorted({r["task"] for r in results})
    cols = min(4, len(tasks))
    rows = -(-len(tasks) // cols)
    palette = plt.rcParams["axes.prop_cycle"].by_key()["color"]  # one colour per variant across all panels
    labels = sorted({variant(r) for r in results}, key=variant_order)
    colour = {v: palette[i % len(palette)] for i, v in enumerate(labels)}
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 3 * rows), squeeze=False)
    for ax, task in zip(axes.flat, tasks, strict=False):
        for r in sorted((r for r in results if r["task"] == task and r["curves"]), key=by_variant):
            grid, mean, std = mean_curve(r)
            ax.plot(grid, mean, label=variant(r), color=colour[variant(r)])
            ax.fill_between(grid, mean - std, mean + std, alpha=0.2, color=colour[variant(r)])
        ax.set_title(task)
        ax.set_xlabel("env steps")
        ax.set_ylabel("return")
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(tasks):]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def analyse(results_dir: str, out_dir: str) -> dict[str, str]:
    results = load_results(results_dir)
    if not results:
        raise FileNotFoundError(f"no run results under {results_dir}/<experiment>/<run>.json")
    written = {"summary": os.path.join(results_dir, "summary.csv"),
               "tables": os.path.join(out_dir, "results_tables.md")}
    write_summary_csv(summary_rows(results), written["summary"])
    os.makedirs(os.path.join(out_dir, "figures"), exist_ok=True)
    with open(written["tables"], "w") as f:
        f.write("# Result tables\n\nWritten by `python -m ppn_jax.analysis`.\n\n" + tables_markdown(results))
    if fill_report(os.path.join(out_dir, "results.md"), results):
        written["report"] = os.path.join(out_dir, "results.md")
    for experiment in sorted({r["experiment"] for r in results}):
        path = os.path.join(out_dir, "figures", f"{experiment}.png")
        plot_experiment([r for r in results if r["experiment"] == experiment], path)
        written[experiment] = path
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ppn_jax.analysis", description=__doc__.splitlines()[0])
    parser.add_argument("results_dir")
    parser.add_argument("--out", default="docs")
    args = parser.parse_args(argv)
    try:
        written = analyse(args.results_dir, args.out)
    except FileNotFoundError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for name, path in written.items():
        print(f"{name}: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
