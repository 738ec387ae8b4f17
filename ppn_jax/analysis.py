"""Statistics, tables and learning-curve plots of sweep results (`RESULTS_DIR/<experiment>/<run>.json`, written by
`ppn_jax.sweep`). `python -m ppn_jax.analysis RESULTS_DIR --out DIR` writes RESULTS_DIR/summary.csv, DIR/results.md
(per experiment: returns, Welch's tests against its controls, CDFs, the transition ablation) and
DIR/figures/<experiment>.png (learning curves).

A seed's final return is its training return: the mean raw return of the episodes of its last 10 iterations
(`runlog.final_returns`); the evaluation return is a deterministic evaluation of the final policy, where the run
made one. Standard deviations are over seeds with ddof = 0 (the normal fit's maximum-likelihood scale). Runs are
compared by Welch's t-test (two-sided) against their experiment's PPO2 and PPN d=2; the paper's analysis fits a
normal to the seeds' final returns and reads its CDF at fixed returns (ant: 2, 20, 200, 2000; walker2d: 4, 40,
400, 4000).
"""

from __future__ import annotations

import csv
import glob
import json
import os
import re
import sys
import warnings
from typing import Any

import numpy as np

from ppn_jax import plots
from ppn_jax.config import reference
from ppn_jax.specs import option_mark

CDF_POINTS = {"ant": (2, 20, 200, 2000), "walker2d": (4, 40, 400, 4000)}
# experiment and variant last: without them the rows of variants that share algo and depth are indistinguishable
COLUMNS = ("task", "algo", "depth", "clipping", "seeds", "steps", "mean_return", "std_return", "eval_mean_return",
           "eval_std_return", "experiment", "variant")


def load_results(folder: str) -> list[dict[str, Any]]:
    """Every result under `folder`, with a run's seed parts (`<run>_seedS`) merged into it (`merge_seed_parts`)."""
    results = []
    for path in sorted(glob.glob(os.path.join(folder, "*", "*.json"))):
        try:
            with open(path) as f:
                result = json.load(f)
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise ResultError(f"result file {path} is not valid JSON ({e}); restore it from version control or "
                              "write it again with its sweep.") from None
        if not isinstance(result, dict) or "final_return_by_seed" not in result:
            raise ResultError(f"result file {path} is not a sweep result (it has no final_return_by_seed).")
        result["experiment"] = os.path.basename(os.path.dirname(path))
        result["run"] = os.path.splitext(os.path.basename(path))[0]
        results.append(result)
    merged = merge_seed_parts(results)
    rows: dict[tuple, str] = {}
    for r in merged:  # one row per label: runs the tables could not tell apart must not share one
        row = (r["experiment"], r["task"], variant(r))
        if row in rows:
            raise ResultError(f"{r['experiment']}/{r['run']} and {r['experiment']}/{rows[row]} would share the row "
                              f"'{row[2]}' on {row[1]}, but they are two runs; their settings differ beyond what "
                              "the label shows.")
        rows[row] = r["run"]
    return merged


class ResultError(ValueError):
    """A result file that cannot be read, or a set of results that cannot be put together (one sentence)."""


class SeedPartError(ResultError):
    """A `<run>_seedS` result that cannot be merged into its run (one sentence)."""


SEED_PART = re.compile(r"^(?P<run>.+)_seed(?P<seed>[0-9]+)$")
PER_SEED = ("final_return_by_seed", "eval_return_by_seed", "curves")
SAME_IN_PARTS = ("task", "algo", "depths", "clipping", "network", "preset", "options", "steps")


def _configs_differ(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Whether two results' recorded configs differ beyond their seeds and where they ran (results that do not
    record one are compared by their other keys alone)."""
    if a.get("config") is None or b.get("config") is None:
        return False
    own = ("seed", "seeds", "run_dir", "run_name")
    return any(a["config"].get(k) != b["config"].get(k) for k in set(a["config"]) | set(b["config"]) if k not in own)


def merge_seed_parts(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Results of one run trained in parts, `<run>` from seed 0 and `<run>_seedS` from seed S, as one result.

    The parts' per-seed values are joined (seed keys are the agents' seeds); `seeds` is the sum; an evaluation or
    ablation counts only where every part has it. A part whose run is missing, that differs from it in anything
    but its seeds, or that repeats one of its seeds raises SeedPartError.
    """
    by_name = {(r["experiment"], r["run"]): dict(r) for r in results}
    for (experiment, name), part in list(by_name.items()):
        match = SEED_PART.match(name)
        if not match:
            continue
        base = by_name.get((experiment, match["run"]))
        if base is None:
            raise SeedPartError(f"{experiment}/{name} adds seeds to {match['run']}, which has no result.")
        if any(base.get(k) != part.get(k) for k in SAME_IN_PARTS) or _configs_differ(base, part) or (
                set(base["final_return_by_seed"]) & set(part["final_return_by_seed"])):
            raise SeedPartError(f"{experiment}/{name} is not more seeds of {match['run']}: it differs in settings or "
                                "repeats a seed.")
        for field in PER_SEED:
            base[field] = None if base.get(field) is None or part.get(field) is None else {**base[field],
                                                                                          **part[field]}
        if base.get("ablation") is not None:
            base["ablation"] = {mode: {**seeds, **part["ablation"][mode]} for mode, seeds in base["ablation"].items()
                                if mode in (part.get("ablation") or {})} or None
        base["seeds"] += part["seeds"]
    return [r for (_, name), r in by_name.items() if not SEED_PART.match(name)]


def variant(result: dict[str, Any]) -> str:
    """A run's label: algorithm, depths, clipping scheme and the options it sets away from the defaults."""
    preset = result.get("preset")
    if preset is not None:  # named by what it changes from the preset
        network = result.get("network")
        label = "PPO2" if result["algo"] == "ppo2" else f"PPN d={result['depth']}"
        label += f" [{preset}]" + (f" ({network} net)" if network != reference(preset).network else "")
    elif result["algo"] == "ppo2":
        label = "PPO2" + (" (baselines net)" if result.get("network") == "baselines" else "")
    else:
        depths = result.get("depths") or {}
        d_pi, d_v, d_r = (depths.get(k, result["depth"]) for k in ("d_pi", "d_v", "d_r"))
        label = f"PPN d={d_pi}" if d_pi == d_v == d_r else f"PPN d_pi={d_pi} d_v={d_v} d_r={d_r}"
        label += {"ungrounded": " ungrounded", "none": " (value, reward unclipped)"}.get(result.get("clipping"), "")
    extras = [option_mark(name, value)[1] for name, value in (result.get("options") or {}).items()]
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


def pm(mean, std) -> str:
    return "" if mean is None else f"{mean:.1f} +- {std:.1f}"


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
            out.append(f"| {task} | {variant(r)} | {pm(*stats(r['final_return_by_seed']))} [{r['seeds']}] | "
                       + " | ".join(cells) + " |")
    return out + [""] if out else []


def pair_table(results: list[dict[str, Any]], pairs: list[list[str]]) -> list[str]:
    """Welch's p between the named pairs of variants (labels as `variant` writes them), per task where both ran:
    comparisons within one experiment that its controls do not make. A pair that no task has raises ValueError."""
    rows = []
    for first, second in pairs:
        found = False
        for task in sorted({r["task"] for r in results}):
            by_label = {variant(r): r for r in results if r["task"] == task}
            if first in by_label and second in by_label:
                found = True
                a, b = (by_label[label] for label in (first, second))
                p = welch_p(list(a["final_return_by_seed"].values()), list(b["final_return_by_seed"].values()))
                rows.append(f"| {task} | {first} | {pm(*stats(a['final_return_by_seed']))} [{a['seeds']}] | {second} | "
                            f"{pm(*stats(b['final_return_by_seed']))} [{b['seeds']}] | "
                            + ("" if p is None else f"{p:.3f}") + " |")
        if not found:
            raise ValueError(f"the pair {first!r} / {second!r} is not among the experiment's variants of any task")
    if not rows:
        return []
    return ["Welch's t-test between pairs of variants of the experiment (two-sided p).", "",
            "| task | variant | return | against | return | p |", "| --- | --- | --- | --- | --- | --- |", *rows, ""]


def ablation_table(results: list[dict[str, Any]]) -> list[str]:
    """The transition ablation: per run, mean +- std over seeds of the return under each action-selection mode."""
    if not results:
        return []
    modes = [m for m in ("mpc", "trajectory", "repeat") if any(m in r["ablation"] for r in results)]
    out = ["Transition ablation: return (sampled actions, plan length d = d_pi) by action selection.", "",
           "| task | variant | " + " | ".join(modes) + " |", "| --- | --- |" + " --- |" * len(modes)]
    for r in sorted(results, key=lambda r: (r["task"], by_variant(r))):
        cells = [pm(*stats(r["ablation"][m])) if m in r["ablation"] else "" for m in modes]
        out.append(f"| {r['task']} | {variant(r)} | " + " | ".join(cells) + " |")
    return out + [""]


def returns_table(results: list[dict[str, Any]]) -> list[str]:
    """Per run: final training return and deterministic evaluation, mean +- std over seeds."""
    out = ["| task | variant | seeds | return (training) | return (evaluation) |", "| --- | --- | ---: | --- | --- |"]
    for r in sorted(results, key=lambda r: (r["task"], by_variant(r))):
        evaluation = pm(*stats(r.get("eval_return_by_seed")))
        out.append(f"| {r['task']} | {variant(r)} | {r['seeds']} | "
                   f"{pm(*stats(r['final_return_by_seed']))} | {evaluation} |")
    return out + [""]


def cdf_tables(results: list[dict[str, Any]], cdf_points: dict[str, tuple] = CDF_POINTS) -> list[str]:
    """For the tasks of `cdf_points` (task name without its `:variant`, to the returns the CDF is read at): per
    variant, a normal fitted to the seeds' final returns, read at those points."""
    out = []
    for task in sorted({r["task"] for r in results}):
        points = cdf_points.get(task.split(":")[0])
        if points is None:
            continue
        runs = sorted((r for r in results if r["task"] == task), key=by_variant)
        out += [f"{task}: a normal fitted to the seeds' final returns, P(return <= x), as in the paper.", "",
                "| variant | " + " | ".join(f"x = {x}" for x in points) + " |", "| --- |" + " --- |" * len(points)]
        for r in runs:
            values = [v for v in r["final_return_by_seed"].values() if v is not None]
            out.append(f"| {variant(r)} | "
                       + " | ".join(f"{p:.3f}" for p in normal_cdf(values, points)) + " |")
        out.append("")
    return out


def _text(block: str | None) -> list[str]:
    return [block.strip(), ""] if block else []


def experiment_section(name: str, results: list[dict[str, Any]], all_results: list[dict[str, Any]],
                       notes: dict[str, Any] | None = None, cdf_points: dict[str, tuple] = CDF_POINTS,
                       figures: str = "figures") -> list[str]:
    """One experiment's markdown: its returns, the tests against its controls, CDFs, the ablation and its figure
    (`<figures>/<name>.png`, relative to the page), with the words of `notes` (title, question, commands, machines,
    controls_from, pairs, findings) where given."""
    notes = notes or {}
    out = [f"## {notes.get('title', name)}", ""] + _text(notes.get("question"))
    commands = notes.get("commands") or []
    if commands:
        out += ["Reproduce:", "", "```bash", *commands, "```", ""]
    if notes.get("machines"):
        out += [f"Machines: {notes['machines'].strip()}", ""]
    out += returns_table(results)
    comparison = comparison_table(results)
    if notes.get("controls_from"):
        comparison += comparison_table(
            results, [r for r in all_results if r["experiment"] == notes["controls_from"] and not r.get("options")])
    comparison += pair_table(results, notes.get("pairs") or [])
    out += comparison + cdf_tables(results, cdf_points) + ablation_table([r for r in results if r.get("ablation")])
    out += [f"![{name}]({figures}/{name}.png)", ""] + _text(notes.get("findings"))
    return out


def analyse(results_dir: str, out_dir: str) -> dict[str, str]:
    """Write RESULTS_DIR/summary.csv, OUT/results.md and OUT/figures/<experiment>.png; returns their paths."""
    results = load_results(results_dir)
    written = write_summary_and_figures(results, results_dir, out_dir)
    out = ["# Results", "", f"Written by `python -m ppn_jax.analysis {results_dir} --out {out_dir}`.", ""]
    for name in sorted({r["experiment"] for r in results}):
        out += experiment_section(name, [r for r in results if r["experiment"] == name], results)
    written["report"] = os.path.join(out_dir, "results.md")
    with open(written["report"], "w") as f:
        f.write("\n".join(out).rstrip() + "\n")
    return written


def write_summary_and_figures(results: list[dict[str, Any]], results_dir: str, out_dir: str) -> dict[str, str]:
    """RESULTS_DIR/summary.csv and OUT/figures/<experiment>.png of loaded results; returns their paths."""
    if not results:
        raise FileNotFoundError(f"no run results under {results_dir}/<experiment>/<run>.json")
    written = {"summary": os.path.join(results_dir, "summary.csv")}
    write_summary_csv(summary_rows(results), written["summary"])
    os.makedirs(os.path.join(out_dir, "figures"), exist_ok=True)
    for experiment in sorted({r["experiment"] for r in results}):
        written[experiment] = os.path.join(out_dir, "figures", f"{experiment}.png")
        plots.plot_experiment([r for r in results if r["experiment"] == experiment], written[experiment],
                              variant, variant_order)
    return written


def main(argv: list[str] | None = None) -> int:
    from ppn_jax.errors import CommandParser

    parser = CommandParser(prog="ppn-analyse", description="Tables, tests and learning curves of sweep results.")
    parser.add_argument("results_dir", help="folder of <experiment>/<run>.json results, as sweeps write them")
    parser.add_argument("--out", default="analysis", help="folder for results.md and figures/ (default: analysis)")
    args = parser.parse_args(argv)
    try:
        written = analyse(args.results_dir, args.out)
    except (FileNotFoundError, ResultError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for name, path in written.items():
        print(f"{name}: {path}", file=sys.stderr)
    return 0


def entry() -> None:
    """The `ppn-analyse` command (and `python -m ppn_jax.analysis`)."""
    sys.exit(main())


if __name__ == "__main__":
    entry()
