"""docs/results.md, this repository's results page, written from the committed results: the paper beside ours, our
PPO2 calibrated against the field's, then one section per experiment (`ppn_jax.analysis`). Run from the repository's
root: `python results/report.py`.

Every number in it is computed here or in `analysis` from `results/<experiment>/<run>.json`; `results/report.yaml`
holds only words and provenance: the introduction, and per experiment its title, question, the commands that
reproduce it, the machines it ran on and what its numbers show. An experiment without an entry still gets its
tables under its folder's name. Where the prose states who is ahead (the claim, PPN on PPO2's network),
report.yaml states the same per row (`claim_verdicts`, `same_network_verdicts`), and the page is written only if
the results agree.
"""

from __future__ import annotations

import os
import sys
from typing import Any

from ppn_jax import analysis, config
from ppn_jax.errors import CommandParser
from ppn_jax.files import read_yaml
from ppn_jax.specs import LAYOUT_FIELDS, option_mark

PAGE_COMMAND = "python results/report.py"

# The paper's returns at 1M steps (its grounded and ungrounded clipping table; OpenAI Gym's MuJoCo -v2 tasks).
PAPER = {
    "hopper": (2172.28, 1356.14), "walker2d": (2937.20, 1717.23), "swimmer": (83.22, 85.27),
    "halfcheetah": (3509.34, 3485.59), "inverted_pendulum": (996.44, 998.47),
    "inverted_double_pendulum": (4336.93, 4071.19), "humanoid": (574.15, 676.31), "ant": (1602.15, 1566.06),
}
# OpenAI baselines' published PPO2 at 1M steps on the same -v2 tasks (its MuJoCo benchmark), where it gives one.
BASELINES_PPO2 = {"halfcheetah": 1669, "hopper": 2316, "inverted_pendulum": 809, "swimmer": 111,
                  "inverted_double_pendulum": 7103, "walker2d": 3425}
# CleanRL's published ppo_continuous_action at 1M steps on Gymnasium's -v4 tasks (its PPO documentation page,
# benchmark tag pr-424: mean +- std over its seeds), where it gives one.
CLEANRL_PPO = {"halfcheetah": (1442.64, 46.03), "walker2d": (2287.95, 571.78), "hopper": (2382.86, 271.74),
               "inverted_pendulum": (963.09, 22.20), "humanoid": (716.11, 49.08)}
CALIBRATION_EXPERIMENT = "calibration"
CLEANRL_EXPERIMENT = "cleanrl"  # CleanRL's own script, run by us (bench/cleanrl_result.py)
# The gym/ task that is each paper task's -v4 successor (any variant: gym/Hopper-v4:newton4 is still Hopper).
GYM_PAPER_TASKS = {"gym/Hopper-v4": "hopper", "gym/Walker2d-v4": "walker2d", "gym/Swimmer-v4": "swimmer",
                   "gym/HalfCheetah-v4": "halfcheetah", "gym/InvertedPendulum-v4": "inverted_pendulum",
                   "gym/InvertedDoublePendulum-v4": "inverted_double_pendulum", "gym/Humanoid-v4": "humanoid",
                   "gym/Ant-v4": "ant"}
GYM_EXPERIMENT = "gym_baseline"
REPORT_NOTES = "report.yaml"
EXPERIMENT_PAGES = "results"  # beside results.md: one page per experiment


def load_notes(results_dir: str) -> dict[str, Any]:
    path = os.path.join(results_dir, REPORT_NOTES)
    if not os.path.exists(path):
        return {}
    return read_yaml(path, "report notes") or {}


def _p(value: float | None) -> str:
    return "" if value is None else f"{value:.3f}"


def _baseline_cells(runs: dict[str, dict[str, Any]]) -> tuple[list[str], list[str]]:
    """(PPO2, PPN d=1, PPN d=2 as mean +- std, the best of the three in bold; Welch's p of each depth against
    PPO2) for one task's runs by variant."""
    cols = [runs.get(v) for v in ("PPO2", "PPN d=1", "PPN d=2")]
    means = [analysis.stats(r["final_return_by_seed"])[0] if r else None for r in cols]
    best = max((m for m in means if m is not None), default=None)
    cells = []
    for r, mean in zip(cols, means, strict=True):
        text = "" if r is None else analysis.pm(*analysis.stats(r["final_return_by_seed"]))
        cells.append(f"**{text}**" if mean is not None and mean == best and means.count(best) == 1 else text)
    ps = [analysis.welch_p(list(r["final_return_by_seed"].values()),
                           list(cols[0]["final_return_by_seed"].values())) if r and cols[0] else None
          for r in cols[1:]]
    return cells, [_p(p) for p in ps]


def reproduces(paper: float, runs: dict[str, dict[str, Any]]) -> str:
    """Whether the paper's PPN return lies within one standard deviation of our seeds' mean at d=1 or d=2: the
    depths where it does, else whether ours lies below or above."""
    within, nearest = [], None
    for depth in (1, 2):
        r = runs.get(f"PPN d={depth}")
        mean, std = analysis.stats(r["final_return_by_seed"]) if r else (None, None)
        if mean is None:
            continue
        if abs(mean - paper) <= std:
            within.append(f"d={depth}")
        if nearest is None or abs(mean - paper) < abs(nearest - paper):
            nearest = mean
    if within:
        return "yes: " + ", ".join(within)
    if nearest is None:
        return ""
    return "no: ours lower" if nearest < paper else "no: ours higher"


def paper_table(results: list[dict[str, Any]]) -> list[str]:
    """Per task: the paper's PPN, and the baseline experiment's PPO2, PPN d=1 and d=2 with Welch's p of each PPN
    depth against PPO2 (bold: the best of our three)."""
    baseline = [r for r in results if r["experiment"] == "baseline" and not r.get("options")]
    if not baseline:
        return []
    out = ["| task | paper: PPN | ours: PPO2 | ours: PPN d=1 | ours: PPN d=2 | p, d=1 vs PPO2 | p, d=2 vs PPO2 |",
           "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for task in PAPER:
        runs = {analysis.variant(r): r for r in baseline if r["task"] == task}
        if runs:
            cells, ps = _baseline_cells(runs)
            out.append(f"| {task} | {PAPER[task][0]:.0f} | " + " | ".join(cells + ps) + " |")
    return out + [""]


def gym_paper_table(results: list[dict[str, Any]]) -> list[str]:
    """Per paper task, on its Gymnasium -v4 successor: the paper's PPN and OpenAI baselines' PPO2 beside our PPO2,
    PPN d=1 and d=2 (Welch's p against PPO2), and whether the paper's PPN return is within our seeds' spread."""
    runs_of = {}
    for r in results:
        paper_task = GYM_PAPER_TASKS.get(r["task"].split(":")[0])
        if r["experiment"] == GYM_EXPERIMENT and not r.get("options") and paper_task:
            runs_of.setdefault(paper_task, {})[analysis.variant(r)] = r
    if not runs_of:
        return []
    out = ["| task | ran as | paper: PPN | baselines: PPO2 | ours: PPO2 | ours: PPN d=1 | ours: PPN d=2 | "
           "p, d=1 vs PPO2 | p, d=2 vs PPO2 | paper's PPN within one std of ours |",
           "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |"]
    for task in PAPER:
        runs = runs_of.get(task)
        if not runs:
            continue
        cells, ps = _baseline_cells(runs)
        ran_as = ", ".join(sorted({f"`{r['task']}`" for r in runs.values()}))
        out.append(f"| {task} | {ran_as} | {PAPER[task][0]:.0f} | {BASELINES_PPO2.get(task, '')} | "
                   + " | ".join(cells + ps) + f" | {reproduces(PAPER[task][0], runs)} |")
    return out + [""]


def _layout(result: dict[str, Any]) -> tuple[int, int]:
    """(envs, steps per env) of a result (results that do not record it ran the defaults)."""
    default = config.reference()
    return result.get("num_envs", default.num_envs), result.get("unroll_length", default.unroll_length)


def _is_calibration(result: dict[str, Any]) -> bool:
    """A PPO2 run in baselines' configuration, in any env layout."""
    return (result["experiment"] == CALIBRATION_EXPERIMENT and result.get("preset") == "baselines"
            and result["algo"] == "ppo2" and result.get("network") == "baselines"
            and set(result.get("options") or {}) <= set(LAYOUT_FIELDS))


def _versus(mean: float, std: float, published: float | None) -> str:
    if published is None:
        return ""
    if abs(mean - published) <= std:
        return "yes"
    return "no: ours lower" if mean < published else "no: ours higher"


def calibration_table(results: list[dict[str, Any]]) -> list[str]:
    """Per task and env layout: our PPO2 in baselines' configuration beside baselines' and CleanRL's published PPO,
    and whether baselines' figure lies within one std of our seeds' mean."""
    rows = sorted((r for r in results if _is_calibration(r)), key=lambda r: (r["task"], -r["seeds"]))
    if not rows:
        return []
    out = ["| task | ran as | envs x steps | seeds | baselines: PPO2 | CleanRL: PPO | ours: PPO2 | ours (evaluation) | "
           "baselines' within one std of ours |", "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | --- |"]
    # CleanRL's script as we ran it (the cleanrl experiment) where CleanRL publishes no figure for the task
    ran_here = {r["task"].split(":")[0]: r for r in results if r["experiment"] == CLEANRL_EXPERIMENT}
    for r in rows:
        task = GYM_PAPER_TASKS.get(r["task"].split(":")[0], r["task"])
        mean, std = analysis.stats(r["final_return_by_seed"])
        cleanrl = CLEANRL_PPO.get(task)
        own_run = ran_here.get(r["task"].split(":")[0])
        cleanrl_cell = analysis.pm(*cleanrl) if cleanrl else (
            f"{analysis.pm(*analysis.stats(own_run['final_return_by_seed']))} "
            f"(our run of its script, {own_run['seeds']} seeds)"
            if own_run else "")
        envs, steps = _layout(r)
        out.append(f"| {task} | `{r['task']}` | {envs} x {steps} | {r['seeds']} | {BASELINES_PPO2.get(task, '')} | "
                   f"{cleanrl_cell} | {analysis.pm(mean, std)} | "
                   f"{analysis.pm(*analysis.stats(r.get('eval_return_by_seed')))} | "
                   f"{_versus(mean, std, BASELINES_PPO2.get(task))} |")
    return out + [""]


def _change(result: dict[str, Any]) -> str:
    """What a run changes from its preset, beyond the env layout."""
    parts = [option_mark(k, v)[1] for k, v in (result.get("options") or {}).items() if k not in LAYOUT_FIELDS]
    if result.get("network") != config.reference(result.get("preset")).network:
        parts.insert(0, f"{result['network']} network")
    return ", ".join(parts)


def ladder_table(results: list[dict[str, Any]]) -> list[str]:
    """Per task: PPO2 in baselines' configuration, each run that changes one setting of it (same env layout), the
    other layouts, and the paper's settings (the Gymnasium baseline's PPO2), with Welch's p against the first."""
    out = ["| task | PPO2 with | seeds | return | p vs baselines' configuration |",
           "| --- | --- | ---: | ---: | ---: |"]
    calibrated = {r["task"] for r in results if _is_calibration(r)}
    for task in sorted(t for t in calibrated if ":" in t or not any(c.startswith(t + ":") for c in calibrated)):
        own = [r for r in results if r["task"] == task and r["algo"] == "ppo2"]
        base = max((r for r in own if _is_calibration(r)), key=lambda r: r["seeds"])
        # the one-setting changes in base's layout, and base's configuration in the other layouts
        rungs = [r for r in own if r["experiment"] == CALIBRATION_EXPERIMENT and r is not base
                 and (_layout(r) == _layout(base)) != _is_calibration(r)]
        # the same configuration on the task's own solver settings (the task without its variant)
        solver = [r for r in results if _is_calibration(r) and ":" in task and r["task"] == task.split(":")[0]
                  and _layout(r) == _layout(base)]
        paper = [r for r in own if r["experiment"] == GYM_EXPERIMENT and not r.get("options")]
        if not rungs and not paper and not solver:
            continue
        values = list(base["final_return_by_seed"].values())
        for r in [base, *sorted(rungs, key=_change), *solver, *paper]:
            if r is base:
                label = "baselines' configuration"
            elif r in paper:
                label = "the paper's settings (PPN's network, std schedule, Huber loss; gym_baseline)"
            elif r in solver:
                label = f"the task's own solver settings (`{r['task']}`)"
            elif _is_calibration(r):
                label = "baselines' configuration, {} x {} layout".format(*_layout(r))
            else:
                label = _change(r)
            p = None if r is base else analysis.welch_p(list(r["final_return_by_seed"].values()), values)
            out.append(f"| {task} | {label} | {r['seeds']} | {analysis.pm(*analysis.stats(r['final_return_by_seed']))}"
                       f" | {_p(p)} |")
    return out + [""] if len(out) > 2 else []


def _returns(result: dict[str, Any]) -> list[float]:
    return list(result["final_return_by_seed"].values())


def _ppo2_label(result: dict[str, Any]) -> str:
    if result["experiment"] == GYM_EXPERIMENT:
        return "the paper's settings"
    label = "baselines' configuration ({} x {})".format(*_layout(result))
    change = _change(result)
    return f"{label} with {change}" if change else label


def strongest_ppo2(results: list[dict[str, Any]], task: str) -> dict[str, Any] | None:
    """The task's PPO2 in baselines' configuration (its run of most seeds), unless a run of the ladder or the
    paper's settings beats it (Welch's p < 0.05), in which case the best of those; without a calibration run, the
    paper's settings."""
    own = [r for r in results if r["task"] == task and r["algo"] == "ppo2"
           and r["experiment"] in (CALIBRATION_EXPERIMENT, GYM_EXPERIMENT) and not (
               r["experiment"] == GYM_EXPERIMENT and r.get("options"))]
    calibrated = [r for r in own if _is_calibration(r)]
    if not calibrated:
        return max(own, key=lambda r: r["seeds"], default=None)
    base = max(calibrated, key=lambda r: r["seeds"])
    mean = analysis.stats(base["final_return_by_seed"])[0]
    better = [r for r in own if analysis.stats(r["final_return_by_seed"])[0] > mean
              and (analysis.welch_p(_returns(r), _returns(base)) or 1.0) < 0.05]
    return max(better, key=lambda r: analysis.stats(r["final_return_by_seed"])[0], default=base)


def _claim_pairs(results: list[dict[str, Any]]) -> list[tuple[str, str, dict[str, Any], dict[str, Any]]]:
    """(task, PPN run's name, PPN run, strongest PPO2) per row of `claim_table`, in its order."""
    pairs = []
    for task in sorted({r["task"] for r in results if r["experiment"] in (CALIBRATION_EXPERIMENT, GYM_EXPERIMENT)
                        and r["task"].split(":")[0] in GYM_PAPER_TASKS},
                       key=lambda t: list(GYM_PAPER_TASKS).index(t.split(":")[0])):
        ppo2 = strongest_ppo2(results, task)
        ppn = [r for r in results if r["task"] == task and r["algo"] == "ppn" and r["experiment"] == GYM_EXPERIMENT]
        if ppo2 is None:
            continue
        for r in sorted(ppn, key=lambda r: (bool(r.get("options")), r["depth"])):
            name = f"d={r['depth']}" + (f" with {_change(r)}" if _change(r) else "")
            pairs.append((GYM_PAPER_TASKS[task.split(":")[0]], name, r, ppo2))
    return pairs


def claim_table(results: list[dict[str, Any]]) -> list[str]:
    """Per Gymnasium task: PPN d=1, d=2 and its best variant at the paper's settings (the Gymnasium baseline's runs)
    against the strongest PPO2 found for it (`strongest_ppo2`), with Welch's p and whether PPN is ahead, level or
    behind at p < 0.05. PPN in baselines' configuration has its own table (`same_network_table`)."""
    out = ["| task | PPN | seeds | return | strongest PPO2 | seeds | return | p | PPN is |",
           "| --- | --- | ---: | ---: | --- | ---: | ---: | ---: | --- |"]
    for task, _, ppn, ppo2 in _claim_pairs(results):
        settings = "the paper's settings" + (f" with {_change(ppn)}" if _change(ppn) else "")
        out.append(_versus_row(task, f"d={ppn['depth']}, {settings}", ppn, ppo2))
    return out + [""] if len(out) > 2 else []


def _verdict(ppn: dict[str, Any], ppo2: dict[str, Any]) -> tuple[float | None, str]:
    """Welch's p of a PPN run against a PPO2 run, and whether PPN is ahead, level or behind at p < 0.05."""
    p = analysis.welch_p(_returns(ppn), _returns(ppo2))
    ahead = analysis.stats(ppn["final_return_by_seed"])[0] > analysis.stats(ppo2["final_return_by_seed"])[0]
    return p, "level" if p is None or p >= 0.05 else ("ahead" if ahead else "behind")


def _versus_row(task: str, ppn_label: str, ppn: dict[str, Any], ppo2: dict[str, Any]) -> str:
    """A PPN run's table row against a PPO2 run: both returns, Welch's p, and ahead, level or behind at p < 0.05."""
    p, verdict = _verdict(ppn, ppo2)
    return (f"| {task} | {ppn_label} | {ppn['seeds']} | {analysis.pm(*analysis.stats(ppn['final_return_by_seed']))} | "
            f"{_ppo2_label(ppo2)} | {ppo2['seeds']} | {analysis.pm(*analysis.stats(ppo2['final_return_by_seed']))} | "
            f"{_p(p)} | {verdict} |")


def _same_network_pairs(results: list[dict[str, Any]]) -> list[tuple[str, str, dict[str, Any], dict[str, Any]]]:
    """(task, PPN run's name, PPN run, PPO2 run) per row of `same_network_table`, in its order."""
    pairs = []
    ppns = [r for r in results if r["experiment"] == CALIBRATION_EXPERIMENT and r["algo"] == "ppn"]
    for r in sorted(ppns, key=lambda r: (GYM_PAPER_TASKS.get(r["task"].split(":")[0], r["task"]), r["depth"])):
        same = [o for o in results if o["experiment"] == CALIBRATION_EXPERIMENT and o["algo"] == "ppo2"
                and o["task"] == r["task"] and o.get("network") == r.get("network") and _layout(o) == _layout(r)
                and (o.get("options") or {}) == (r.get("options") or {})]
        if same:
            pairs.append((GYM_PAPER_TASKS.get(r["task"].split(":")[0], r["task"]), f"d={r['depth']}", r,
                          max(same, key=lambda o: o["seeds"])))
    return pairs


def same_network_table(results: list[dict[str, Any]]) -> list[str]:
    """Per task: PPN in baselines' configuration on PPN's network against PPO2 in the same configuration on the same
    network (same layout, same program), so that the transition model's effect stands apart from the network's."""
    out = ["| task | PPN | seeds | return | PPO2, same settings and network | seeds | return | p | PPN is |",
           "| --- | --- | ---: | ---: | --- | ---: | ---: | ---: | --- |"]
    out += [_versus_row(task, name, ppn, ppo2) for task, name, ppn, ppo2 in _same_network_pairs(results)]
    return out + [""] if len(out) > 2 else []


def check_verdicts(stated: dict[str, dict[str, str]] | None, pairs: list, where: str) -> None:
    """The verdicts that a section's prose states (`stated`: {task: {PPN run's name: ahead | level | behind}}, from
    report.yaml) against its table's (`pairs`): every row stated, and as the results have it; else a ResultError
    naming the row."""
    stated = stated or {}
    computed = {(task, name): _verdict(ppn, ppo2) for task, name, ppn, ppo2 in pairs}
    for (task, name), (p, verdict) in computed.items():
        said = (stated.get(task) or {}).get(name)
        if said is None:
            raise analysis.ResultError(f"{REPORT_NOTES}: {where} states no verdict for {task} {name}, which the "
                                       f"results put {verdict} (p = {_p(p)}); add it, and say it in the prose.")
        if said != verdict:
            raise analysis.ResultError(f"{REPORT_NOTES}: {where} says {task} {name} is {said}, but the results put it "
                                       f"{verdict} (p = {_p(p)}); correct the verdict and the prose that states it.")
    for task, names in stated.items():
        for name in names or {}:
            if (task, name) not in computed:
                raise analysis.ResultError(f"{REPORT_NOTES}: {where} states a verdict for {task} {name}, which has no "
                                           "row in its table.")


def _text(block: str | None) -> list[str]:
    return [block.strip(), ""] if block else []


# The paper's CDF points for its tasks and their Gymnasium successors.
CDF_POINTS = {**analysis.CDF_POINTS, **{gym: analysis.CDF_POINTS[paper] for gym, paper in GYM_PAPER_TASKS.items()
                                        if paper in analysis.CDF_POINTS}}


def write_report(results: list[dict[str, Any]], results_dir: str, path: str) -> str:
    notes = load_notes(results_dir)
    sections = notes.get("experiments") or {}
    experiments = sorted({r["experiment"] for r in results})
    order = [e for e in sections if e in experiments] + [e for e in experiments if e not in sections]
    out = ["# Results", "", f"Written by `{PAGE_COMMAND}` from `results/*/*.json`: its words come from "
           "`results/report.yaml`, its numbers from the results alone.", ""]
    out += _text(notes.get("intro"))
    table = paper_table(results)
    if table:
        out += ["## Beside the paper", ""] + _text(notes.get("paper")) + table + _text(notes.get("paper_after"))
    table = gym_paper_table(results)
    if table:
        out += ["## Beside the paper, on Gymnasium's tasks", ""] + _text(notes.get("gym_paper")) + table
        out += _text(notes.get("gym_paper_after"))
    table = calibration_table(results)
    if table:
        out += ["## Calibrated against the field's PPO2", ""] + _text(notes.get("calibration")) + table
        out += _text(notes.get("calibration_after"))
        out += ["### From baselines' configuration to the paper's settings", ""] + _text(notes.get("ladder"))
        out += ladder_table(results) + _text(notes.get("ladder_after"))
        out += ["### The paper's claim against the strongest PPO2", ""] + _text(notes.get("claim"))
        check_verdicts(notes.get("claim_verdicts"), _claim_pairs(results), "claim_verdicts")
        out += claim_table(results) + _text(notes.get("claim_after"))
        table = same_network_table(results)
        if table:
            check_verdicts(notes.get("same_network_verdicts"), _same_network_pairs(results), "same_network_verdicts")
            out += ["### PPN against PPO2 on the same network", ""] + _text(notes.get("same_network")) + table
            out += _text(notes.get("same_network_after"))
    out += ["## Every experiment", "", "Each page has the experiment's returns, tests, CDFs, ablations and learning "
            "curves, and the commands that reproduce it:", ""]
    pages = os.path.join(os.path.dirname(path), EXPERIMENT_PAGES)
    os.makedirs(pages, exist_ok=True)
    for name in order:
        section = dict(sections.get(name) or {})
        commands = section.get("commands") or []
        out.append(f"- [{section.get('title', name)}]({EXPERIMENT_PAGES}/{name}.md)"
                   + (f": `{commands[0]}`" if commands else ""))
        if commands:
            section["commands"] = [*commands, PAGE_COMMAND]
        page = ["# Results: " + section.get("title", name), "", f"Written by `{PAGE_COMMAND}`; the summary is "
                "[results.md](../results.md).", ""]
        page += analysis.experiment_section(name, [r for r in results if r["experiment"] == name], results,
                                            section, CDF_POINTS, figures="../figures")[2:]
        _write(os.path.join(pages, f"{name}.md"), page)
    _write(path, out)
    return path


def _write(path: str, lines: list[str]) -> None:
    with open(path, "w") as f:
        f.write("\n".join(lines).rstrip() + "\n")


def analyse(results_dir: str, out_dir: str) -> dict[str, str]:
    """Write RESULTS_DIR/summary.csv, OUT/results.md and OUT/figures/<experiment>.png; returns their paths."""
    results = analysis.load_results(results_dir)
    written = analysis.write_summary_and_figures(results, results_dir, out_dir)
    written["report"] = write_report(results, results_dir, os.path.join(out_dir, "results.md"))
    return written


def main(argv: list[str] | None = None) -> int:
    parser = CommandParser(prog=PAGE_COMMAND, description=__doc__.splitlines()[0])
    parser.add_argument("results_dir", nargs="?", default="results",
                        help="folder of <experiment>/<run>.json results and report.yaml (default: results)")
    parser.add_argument("--out", default="docs", help="folder for results.md and figures/ (default: docs)")
    args = parser.parse_args(argv)
    try:
        written = analyse(args.results_dir, args.out)
    except (FileNotFoundError, analysis.ResultError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for name, path in written.items():
        print(f"{name}: {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
