"""docs/benchmarks.md, the short page: one table per card, each row one result file's headline figures, and the
commands that make them. `python bench/report.py` writes it beside the detailed page (docs/benchmarks-details.md).
"""

from __future__ import annotations

import numpy as np

from ppn_jax.analysis import pm, stats, welch_p


def count(x) -> str:
    return f"{x:,.0f}" if x else ""


def ratio(a, b) -> str:
    return f"{a / b:.2f}" if a and b else ""


def nested_loops(loops: list[dict]) -> list[dict]:
    """A kernel count's loops, each followed by the loops inside it."""
    return [nested for loop in loops for nested in (loop, *nested_loops(loop["loops"]))]


def qualifiers(result: dict) -> str:
    """"; LABEL; XLA_FLAGS=..." of a result kept beside the current code's (its label) or run under XLA flags."""
    return ((f"; {result['label']}" if result.get("label") else "")
            + (f"; XLA_FLAGS={result['xla_flags']}" if result.get("xla_flags") else ""))


def card(result: dict) -> str:
    """The machine a result was measured on, as its table's heading names it."""
    if result.get("kind") == "learning_check":
        result = result["tasks"][0]["after"]
    name = result.get("device_kind") or result.get("card") or "?"
    return "CPU" if name.lower() == "cpu" else name


def _throughput(result: dict) -> list[tuple[str, str]]:
    seeds = f"{result['seeds']} seed" + "s" * (result["seeds"] != 1)
    what = (f"{result['task']}, {result['setting']} setting ({result['num_envs']} envs x "
            f"{result['unroll_length']} steps, {seeds})")
    ppn = result.get("ppn_unrolled_sps") or result.get("ppn_sps") or {}
    ppo2, brax = result.get("ppo2_sps"), result.get("brax_ppo_sps")
    figures = [("raw simulator", result.get("raw_env_sps")), ("ppo2", ppo2),
               *((f"ppn d={d}", sps) for d, sps in sorted(ppn.items(), key=lambda kv: int(kv[0]))),
               ("brax PPO (one seed)", brax)]
    shown = "; ".join(f"{name} {count(sps)}" for name, sps in figures if sps)
    # brax's PPO trains one seed: against several of ours the ratio compares unequal work
    ratios = [f"ppo2 / brax PPO {ratio(ppo2, brax)}"] if brax and result["seeds"] == 1 else []
    ratios += [f"ppn d={d} / ppo2 {ratio(sps, ppo2)}" for d, sps in sorted(ppn.items(), key=lambda kv: int(kv[0]))]
    return [(f"{what}: env steps/s", shown), *([(f"{what}: ratios", "; ".join(ratios))] if ratios else [])]


START_NAMES = {"fresh": "fresh start", "cached": "cached start",
               "fresh_in_turn": "fresh start, the evaluation compiled after training"}


def _paper_run(result: dict) -> list[tuple[str, str]]:
    what = (f"{result['task']}, the paper's study as one command ({result['algo']} d={result['depth']}, "
            f"{result['seeds']} seeds{qualifiers(result)})")
    return [(f"{what}, {START_NAMES.get(name, name)} ({start['env_steps']:,} steps per seed)",
             f"wall {start['wall_s']:.1f} s: compile {start['compile_s']:.1f}, training {start['train_s']:.1f}, "
             f"evaluation {start.get('eval_s') or 0:.1f}")
            for name, start in result["starts"].items()]


def _kernels(result: dict) -> list[tuple[str, str]]:
    depth = f" d={result['depth']}" if result.get("depth") else ""
    label = f", {result['label']}" if result.get("label") else ""
    per_pass = {loop["role"]: loop["kernels_per_pass"] for loop in nested_loops(result["loops"])}
    shown = [f"{role} {count(per_pass[role])}" for role in ("rollout step", "epoch", "minibatch step")
             if role in per_pass]
    seeds = f"{result['seeds']} seed" + "s" * (result["seeds"] != 1)
    what = f"kernels of {result['task']}, {result['algo']}{depth}{label} ({seeds} x {result['num_envs']} envs)"
    return [(what, "; ".join([*shown, f"iteration {count(result['kernels_per_iteration'])}"]))]


def _scaling(result: dict) -> list[tuple[str, str]]:
    rows = []
    for axis, unit in (("envs", "envs"), ("seeds", f"x {result['per_seed_envs']} envs")):
        for key, line in result["sps"][axis].items():
            points = sorted(line.items(), key=lambda kv: int(kv[0]))
            rows.append((f"{result['task']}, {key.replace('_d', ' d=')}: env steps/s against {axis}",
                         "; ".join(f"{x} {unit} {count(sps)}" for x, sps in points)))
    return rows


def _by_task(figures: dict[str, str]) -> dict[str, str]:
    """{"TASK:VARIANT": "VARIANT figure"} -> {TASK: "VARIANT figure; ..."}, in the result's order."""
    by_task: dict[str, list[str]] = {}
    for key, figure in figures.items():
        by_task.setdefault(key.split(":")[0], []).append(figure)
    return {name: "; ".join(shown) for name, shown in by_task.items()}


def _gym_speed(result: dict) -> list[tuple[str, str]]:
    figures = {key: f"{key.split(':')[1].replace('brax', 'brax port')} {count(sps)}"
               for key, sps in result["sps"].items()}
    return [(f"gym/{name}: raw env steps/s ({result['num_envs']} envs{qualifiers(result)})", shown)
            for name, shown in _by_task(figures).items()]


def _gym_agreement(result: dict) -> list[tuple[str, str]]:
    figures = {key: f"{key.split(':')[1]} {row['obs_error']:.1e}" for key, row in result["agreement"].items()}
    return [(f"gym/{name} against Gymnasium: observation error, re-synced", shown)
            for name, shown in _by_task(figures).items()]


def _gym_model_changes(result: dict) -> list[tuple[str, str]]:
    return [(f"{result['task']}, MJX against MuJoCo in float64, {label}",
             f"{row['parted']:.3f} of {result['steps']} steps apart; largest error {row['max_error']:.1e}")
            for label, row in result["changes"].items()]


def _learning_check(result: dict) -> list[tuple[str, str]]:
    after, before = result["labels"]
    rows = []
    for task in result["tasks"]:
        sides = [task[side]["final_return_by_seed"] for side in ("after", "before")]
        p = welch_p(*(list(by_seed.values()) for by_seed in sides))
        rows.append((f"learning check, {result['lever']}: {task['task']}, final return ({task['seeds']} seeds)",
                     f"{after} {pm(*stats(sides[0]))}; {before} {pm(*stats(sides[1]))}"
                     + ("" if p is None else f"; p {p:.2f}")))
    return rows


def _study_run(result: dict) -> list[tuple[str, str]]:
    timed = len(result["tasks"]) - len(result["tasks_left"])
    shown = f"{result['wall_s']:.1f} s" if result["wall_s"] is not None else "not yet summed"
    return [(f"the {result['sweep']} sweep, wall time ({timed} of {len(result['tasks'])} tasks timed)",
             f"{shown}; " + "; ".join(f"{' '.join(p['tasks'])} {p['wall_s']:.1f} s" for p in result["parts"]))]


def _heads_check(result: dict) -> list[tuple[str, str]]:
    one, apart = (float(np.median(result["sps"][side])) for side in ("one_matmul", "head_by_head"))
    return [(f"{result['task']}, {result['algo']} d={result['depth']}, {result['num_envs']} envs x {result['seeds']} "
             "seeds: the heads as one matmul / one by one", f"{one / apart:.3f} ({count(one)} / {count(apart)})")]


def _line_search(result: dict) -> list[tuple[str, str]]:
    ratios = "; ".join(f"{task} {row['early_stop_sps'] / row['fixed_sps']:.2f}"
                       for task, row in result["tasks"].items())
    return [(f"MJX's line search stopped with the batch's searches, env steps/s against its fixed loop "
             f"({result['num_envs']} envs)", ratios)]


HEADLINES = {None: _throughput, "paper_run": _paper_run, "kernels": _kernels, "scaling": _scaling,
             "study_run": _study_run, "gym_speed": _gym_speed, "gym_agreement": _gym_agreement,
             "gym_model_changes": _gym_model_changes, "learning_check": _learning_check,
             "heads_check": _heads_check, "line_search": _line_search}


def render_cards(loaded: list[tuple[str, dict]], words: dict) -> str:
    """The short page: the words' introduction and commands, then per card (in order of first appearance) one table
    of every result file's headline figures."""
    out = ["# Benchmarks", "", words.get("intro", "").strip(), ""]
    by_card: dict[str, list[str]] = {}
    for name, result in loaded:
        link = f"[{name}](../bench/results/{name})"
        by_card.setdefault(card(result), []).extend(
            f"| {what} | {figures} | {link} |" for what, figures in HEADLINES[result.get("kind")](result))
    for name, rows in by_card.items():
        out += [f"## {name}", "", "| benchmark | figures | result |", "| --- | --- | --- |", *rows, ""]
    return "\n".join(out).replace("\n\n\n", "\n\n").rstrip() + "\n"
