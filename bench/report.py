"""docs/benchmarks.md (one table per card, `cards.py`) and docs/benchmarks-details.md (each result's own table, what
it shows, the goals and the mechanisms) from bench/results/*.json (written by bench/throughput.py,
bench/gym_tasks.py, bench/scaling.py, bench/paper_run.py, bench/kernels.py and bench/learning_check.py) and the words
of bench/report.yaml.

Every figure is read from a result file or computed from one: env steps per second, their ratios against the raw
simulator, our PPO2 and brax's PPO of the same run, and where a step's time goes (microseconds per env step of each
variant, and the differences that isolate the updates, the rollout and each depth of PPN), and the goals table's
figures, each computed from the result file its row names.
Usage: python bench/report.py [--results bench/results] [--out docs/benchmarks.md]   (the details beside it)
"""

from __future__ import annotations

import argparse
import glob
import json
import os

import numpy as np
import yaml
from cards import count, nested_loops, qualifiers, ratio, render_cards

from ppn_jax.analysis import pm, stats, welch_p

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def variants(result: dict) -> list[tuple[str, str, float | None]]:
    """(label, compile key, env steps/s) of every variant the run measured, in the table's order."""
    rows = [("raw simulator", "raw_env", result.get("raw_env_sps")), ("ppo2", "ppo2", result.get("ppo2_sps")),
            ("ppo2, 1 epoch", "ppo2_1_epoch", result.get("ppo2_1_epoch_sps")),
            ("ppo2, per-segment reset states", "ppo2_segment_resets", result.get("ppo2_segment_resets_sps")),
            ("ppo2, minibatches gathered by index", "ppo2_index_gather", result.get("ppo2_index_gather_sps")),
            ("ppo2, bfloat16 layers", "ppo2_bfloat16", result.get("ppo2_bfloat16_sps"))]
    looped = result.get("ppn_unroll_depth") is False
    for depth, sps in sorted((result.get("ppn_sps") or {}).items(), key=lambda kv: int(kv[0])):
        rows.append((f"ppn d={depth}" + (", depth rollout as a loop" if looped else ""), f"ppn_d{depth}", sps))
    for depth, sps in sorted((result.get("ppn_unrolled_sps") or {}).items(), key=lambda kv: int(kv[0])):
        rows.append((f"ppn d={depth}, unrolled", f"ppn_d{depth}_unrolled", sps))
    for depth, sps in sorted((result.get("ppn_scanned_sps") or {}).items(), key=lambda kv: int(kv[0])):
        rows.append((f"ppn d={depth}, depth rollout as a loop", f"ppn_d{depth}_scanned", sps))
    for depth, sps in sorted((result.get("ppn_index_gather_sps") or {}).items(), key=lambda kv: int(kv[0])):
        rows.append((f"ppn d={depth}, minibatches gathered by index", f"ppn_d{depth}_index_gather", sps))
    for depth, sps in sorted((result.get("ppn_bfloat16_sps") or {}).items(), key=lambda kv: int(kv[0])):
        rows.append((f"ppn d={depth}, bfloat16 layers", f"ppn_d{depth}_bfloat16", sps))
    rows.append(("brax PPO (one seed)", "brax_ppo_total_run", result.get("brax_ppo_sps")))
    return [row for row in rows if row[2] is not None]


def table(result: dict) -> list[str]:
    raw, ppo2, brax = result.get("raw_env_sps"), result.get("ppo2_sps"), result.get("brax_ppo_sps")
    compile_s = result.get("compile_s") or {}
    out = ["| variant | env steps/s | / raw | / ppo2 | / brax PPO | us per env step | compile s |",
           "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for label, key, sps in variants(result):
        seconds = compile_s.get(key)
        out.append(f"| {label} | {sps:,.0f} | {ratio(sps, raw)} | {ratio(sps, ppo2)} | {ratio(sps, brax)} | "
                   f"{1e6 / sps:.3f} | {'' if seconds is None else f'{seconds:.0f}'} |")
    return out + [""]


def time_split(result: dict) -> list[str]:
    """Where PPO2's and PPN's time per env step goes, from the variants' differences."""
    us = split_us(result)
    if not us:
        return []
    epochs = result["epochs"]
    out = [f"- the simulator: {us['simulator']:.3f} us per env step, of PPO2's {us['ppo2']:.3f};",
           f"- {epochs} epochs of updates: {us['updates']:.3f} us per sample ((ppo2 - ppo2, 1 epoch) x {epochs}/"
           f"{epochs - 1});",
           f"- the rollout's own work over the bare simulator (policy, normalisation, stores, auto-reset, GAE, "
           f"windows): {us['rollout']:.3f} us;"]
    ppn = result.get("ppn_unrolled_sps") or result.get("ppn_sps") or {}
    extra = [f"d={d}: +{1e6 / sps - us['ppo2']:.3f}" for d, sps in sorted(ppn.items(), key=lambda kv: int(kv[0]))]
    if extra:
        out.append(f"- PPN over PPO2, per sample: {', '.join(extra)} us.")
    return out + [""]


def split_us(result: dict) -> dict:
    """Microseconds per env step of the simulator, the rollout's own work and the updates, from the variants'
    differences (empty where the run lacks the raw simulator, PPO2 or PPO2 with one epoch)."""
    raw, ppo2, one_epoch = (result.get(k) for k in ("raw_env_sps", "ppo2_sps", "ppo2_1_epoch_sps"))
    if not (raw and ppo2 and one_epoch):
        return {}
    epochs = result["epochs"]
    us = {name: 1e6 / sps for name, sps in (("raw", raw), ("ppo2", ppo2), ("one", one_epoch))}
    updates = (us["ppo2"] - us["one"]) * epochs / (epochs - 1)
    return {"simulator": us["raw"], "ppo2": us["ppo2"], "updates": updates,
            "rollout": us["one"] - us["raw"] - updates / epochs,
            # PPO2 / raw if the rollout's own work cost nothing: what the updates alone leave
            "ceiling_without_rollout": us["raw"] / (us["raw"] + updates)}


def heading(result: dict) -> str:
    seeds = result["seeds"]
    return (f"## {result['device_kind']}: {result['task']}, {result['setting']} setting ({result['num_envs']} envs x "
            f"{result['unroll_length']} steps, {seeds} seed{'s' if seeds > 1 else ''}, {result['num_minibatches']} "
            f"minibatches, {result['epochs']} epochs; jax {result['jax_version']}{qualifiers(result)})")


def _versions(result: dict) -> str:
    return ", ".join(f"{name} {version}" for name, version in (result.get("versions") or {}).items())


def gym_speed(result: dict) -> tuple[str, list[str]]:
    """(heading, table) of the gym/ tasks' speed: env steps per second of each variant and of brax's port."""
    sps = result["sps"]
    names = list(dict.fromkeys(key.split(":")[0] for key in sps))
    variants = list(dict.fromkeys(key.split(":")[1] for key in sps if not key.endswith(":brax")))
    title = (f"## {result['device_kind']}: gym/ tasks' raw speed ({result['num_envs']} envs, {result['steps']} env "
             f"steps per call; {_versions(result)}{qualifiers(result)})")
    header = [*variants, "brax's port", *(f"{v} / port" for v in variants)]
    out = ["| task | " + " | ".join(header) + " |", "| --- |" + " ---: |" * (2 * len(variants) + 1)]
    for name in names:  # a run cut short leaves cells empty
        port = sps.get(f"{name}:brax")
        cells = [count(sps.get(f"{name}:{v}")) for v in variants] + [count(port)]
        cells += [ratio(sps.get(f"{name}:{v}"), port) for v in variants]
        out.append(f"| {name} | " + " | ".join(cells) + " |")
    return title, out + [""]


def gym_agreement(result: dict) -> tuple[str, list[str]]:
    """(heading, table) of how far each gym/ task and variant lands from Gymnasium's own environment."""
    title = f"## gym/ tasks against Gymnasium ({result['device_kind']}; {_versions(result)})"
    out = ["| task | variant | obs error, re-synced | reward error, re-synced | termination disagrees | "
           "free-running: parts at step |", "| --- | --- | ---: | ---: | ---: | ---: |"]
    for key, row in result["agreement"].items():
        name, variant = key.split(":")
        parted = row["free_parted_at"] if row["free_parted_at"] is not None else f"none in {row['free_steps']}"
        out.append(f"| {name} | {variant} | {row['obs_error']:.1e} | {row['reward_error']:.1e} | "
                   f"{row['termination_mismatches']} of {row['steps']} | {parted} |")
    return title, out + [""]


def gym_model_changes(result: dict) -> tuple[str, list[str]]:
    """(heading, table) of where MJX and MuJoCo part on one task's model, per change made to both."""
    title = (f"## {result['task']}: MJX against MuJoCo, both in float64, per model change ({result['device_kind']}; "
             f"{_versions(result)})")
    out = [f"Share of {result['steps']} physics steps whose velocities differ by more than {result['apart']:g} of "
           "their scale:", "", "| model | all steps | steps with contacts | steps without | largest error |",
           "| --- | ---: | ---: | ---: | ---: |"]
    for label, row in result["changes"].items():
        cells = [f"{row[k]:.3f}" if row[k] is not None else "" for k in ("parted", "with_contacts", "without_contacts")]
        out.append(f"| {label} | " + " | ".join(cells) + f" | {row['max_error']:.1e} |")
    return title, out + [""]


SCALING_LINES = (("raw", "raw simulator"), ("ppo2", "ppo2"), ("ppn_d2", "ppn d=2"))


def scaling_figure_name(result: dict) -> str:
    return f"{result['card']}-{result['task']}-scaling.png"


def scaling(result: dict) -> tuple[str, list[str]]:
    """(heading, tables and figure link) of how env steps per second grow with envs and with vmapped seeds."""
    title = (f"## {result['device_kind']}: {result['task']}, cost against work ({result['unroll_length']} steps per "
             f"segment, {result['num_minibatches']} minibatches, {result['epochs']} epochs; jax "
             f"{result['jax_version']})")
    out = []
    for axis, label in (("envs", "envs (one seed)"), ("seeds", f"seeds ({result['per_seed_envs']} envs each)")):
        sps = result["sps"][axis]
        xs = sorted({int(x) for line in sps.values() for x in line})
        out += [f"| {label} | " + " | ".join(name for _, name in SCALING_LINES) + " | ppo2 / raw | ppn d=2 / raw |",
                "| ---: |" + " ---: |" * (len(SCALING_LINES) + 2)]
        for x in xs:
            cells = [sps.get(key, {}).get(str(x)) for key, _ in SCALING_LINES]
            out.append(f"| {x} | " + " | ".join(count(c) for c in cells) + f" | {ratio(cells[1], cells[0])} | "
                       f"{ratio(cells[2], cells[0])} |")
        out.append("")
    return title, [*out, f"![env steps per second against work](figures/{scaling_figure_name(result)})", ""]


def draw_scaling(result: dict, path: str) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4))
    axes = fig.subplots(1, 2, sharey=True)
    for ax, (axis, label) in zip(axes, (("envs", "envs (one seed)"),
                                        ("seeds", f"seeds vmapped ({result['per_seed_envs']} envs each)")),
                                 strict=True):
        for key, name in SCALING_LINES:
            line = result["sps"][axis].get(key, {})
            xs = sorted(int(x) for x in line)
            ax.plot(xs, [line[str(x)] for x in xs], marker="o", label=name)
        ax.set_xscale("log", base=2)
        ax.set(yscale="log", xlabel=label)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("env steps per second")
    axes[0].legend()
    fig.suptitle(f"{result['device_kind']}: {result['task']}")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def paper_run(result: dict) -> tuple[str, list[str]]:
    """(heading, table) of the paper's study run as one command: each start's wall time and where it went."""
    fresh = result["starts"]["fresh"]
    title = (f"## {result['device_kind']}: {result['task']}, the paper's study as one command ({result['algo']} "
             f"d={result['depth']}, {result['seeds']} seeds; {_versions(fresh)}{qualifiers(result)})")
    parts = ("task", "init", "trace", "xla")
    # Results from starts that compiled the init program on a thread beside the others keep that time apart.
    beside = any("init_xla_s" in start for start in result["starts"].values())
    out = ["| start | steps per seed | wall s | compiled in s | " + " | ".join(parts) + " | "
           + ("init's xla, beside | " if beside else "") + "train s | evaluation s | env steps/s |",
           "| --- |" + " ---: |" * (len(parts) + 6 + beside)]
    for name, start in result["starts"].items():
        split = start.get("compile_parts_s") or {}
        init_xla = f" {start['init_xla_s']:.1f} |" if beside else ""
        out.append(f"| {name} | {start['env_steps']:,} | {start['wall_s']:.1f} | {start['compile_s']:.1f} | "
                   + " | ".join(f"{split[p]:.1f}" if p in split else "" for p in parts)
                   + f" |{init_xla} {start['train_s']:.1f} | {start.get('eval_s') or 0:.1f} | "
                   f"{count(start['sps'])} |")
    return title, [*out, "", "Commands: " + "; ".join(f"`{s['command']}`" for s in result["starts"].values()), ""]


def _value(result: dict, path: str) -> float | None:
    """A figure of a result by its dotted path; `split.NAME` is a figure of `split_us`, `loop.ROLE` the kernels per
    pass of a kernel count's loop of that role, at any depth."""
    if path.startswith("split."):
        return split_us(result).get(path.removeprefix("split."))
    if path.startswith("loop."):
        return next((loop["kernels_per_pass"] for loop in nested_loops(result.get("loops", []))
                     if loop["role"] == path.removeprefix("loop.")), None)
    value = result
    for key in path.split("."):
        value = value.get(key) if isinstance(value, dict) else None
    return value


def goals(results: dict[str, dict], rows: list[dict]) -> list[str]:
    """The goals table: each goal's figure now, computed from the result file it names, and whether it is met."""
    out = ["| what | measured in | now | goal | met |", "| --- | --- | ---: | ---: | --- |"]
    why = []
    for row in rows:
        result = results.get(row["file"])
        now = None if result is None else _value(result, row["of"])
        if now is not None and row.get("over"):
            over = _value(result, row["over"])
            now = now / over if over else None
        bound, limit = next(iter(row["goal"].items()))
        met = "" if now is None else ("yes" if (now >= limit if bound == "at_least" else now <= limit) else "no")
        shown = "not measured" if now is None else f"{now:.{row.get('digits', 2)}f}{row.get('unit', '')}"
        if now is None and result is not None and result.get("kind") == "study_run":  # timed in parts, not all yet
            timed = len(result["tasks"]) - len(result["tasks_left"])
            shown = (f"{sum(p['wall_s'] for p in result['parts']):.0f}{row.get('unit', '')} for {timed} of "
                     f"{len(result['tasks'])} tasks")
        sign = ">=" if bound == "at_least" else "<="
        out.append(f"| {row['what']} | {row['file']} | {shown} | {sign} {limit}{row.get('unit', '')} | {met} |")
        if row.get("why"):
            why.append(f"- *{row['what']}*: {' '.join(row['why'].split())}")
    return [*out, "", *why, ""]


def load_results(results_dir: str) -> list[tuple[str, dict]]:
    """(file name, result) of every result file, in name order."""
    loaded = []
    for path in sorted(glob.glob(os.path.join(results_dir, "*.json"))):
        with open(path) as f:
            loaded.append((os.path.basename(path), json.load(f)))
    return loaded


def kernels(result: dict) -> tuple[str, list[str]]:
    """(heading, table) of a kernel count: per loop of the training iteration, its trip count, kernels per pass and
    the op names that dominate its body."""
    depth = f" d={result['depth']}" if result.get("depth") else ""
    depth += f", {result['label']}" if result.get("label") else ""  # a count kept beside the current code's
    seeds = f"{result['seeds']} seed" + "s" * (result["seeds"] != 1)
    title = (f"## {result['card']}: kernels of {result['task']}, {result['algo']}{depth} ({seeds} x "
             f"{result['num_envs']} envs x {result['unroll_length']} steps, {result['num_minibatches']} minibatches, "
             f"{result['num_epochs']} epochs; jax {result['jax_version']})")
    out = ["| loop | trip count | kernels per pass | most frequent in its body |", "| --- | ---: | ---: | --- |"]

    def rows(loops: list[dict], parent: int | None, level: int) -> None:
        for loop in loops:
            share = (loop["trip_count"] or 1) * loop["kernels_per_pass"]
            if parent is not None and loop["role"] != "minibatch step" and share < parent / 10:
                continue  # small inner loops (the PRNG's rounds) are counted in their parents' passes
            top = ", ".join(f"{name} {n}" for name, n in loop["top_ops"])
            trip = loop["trip_count"] if loop["trip_count"] is not None else "data-dependent"
            out.append(f"| {'- ' * level}{loop['role']} | {trip} | {count(loop['kernels_per_pass'])} | {top} |")
            rows(loop["loops"], loop["kernels_per_pass"], level + 1)  # the solver's loops lie two levels down

    rows([loop for loop in result["loops"]  # the loops that hold at least 1% of the iteration's kernels
          if (loop["trip_count"] or 1) * loop["kernels_per_pass"] >= result["kernels_per_iteration"] / 100], None, 0)
    out.append(f"| whole iteration | 1 | {count(result['kernels_per_iteration'])} | |")
    return title, out + [""]


def learning_check(result: dict) -> tuple[str, list[str]]:
    """(heading, table) of a lever's learning check: per task, the final and evaluation returns (mean +- std over
    seeds) with the code after and before the lever, and Welch's p between them."""
    after, before = result["labels"]
    title = f"## Learning check: {result['lever']}"
    out = [f"| task | seeds x steps | final, {after} | final, {before} | p | eval, {after} | eval, {before} | p |",
           "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for row in result["tasks"]:
        cells = []
        for key in ("final_return_by_seed", "eval_return_by_seed"):
            sides = [row[side][key] for side in ("after", "before")]
            p = welch_p(*(list(by_seed.values()) for by_seed in sides))
            cells += [pm(*stats(by_seed)) for by_seed in sides] + ["" if p is None else f"{p:.2f}"]
        out.append(f"| {row['task']} | {row['seeds']} x {row['env_steps']:,} | " + " | ".join(cells) + " |")
    versions = result["tasks"][0]["after"].get("versions", {})
    out += ["", f"`{result['command']}` on {result['tasks'][0]['after'].get('device_kind', '?')} (jax "
            f"{versions.get('jax', '?')}, mujoco-mjx {versions.get('mujoco-mjx', '?')}), each side from its own code."]
    return title, out + [""]


def study_run(result: dict) -> tuple[str, list[str]]:
    """(heading, table) of a sweep timed in parts: each part's wall time and, per task, its programs' compile and
    training seconds."""
    title = f"## {result['device_kind']}: the {result['sweep']} sweep, timed ({_versions(result)})"
    out = ["| part | wall s | task | programs | compile s | train s |", "| --- | ---: | --- | ---: | ---: | ---: |"]
    for part in result["parts"]:
        for k, (task, row) in enumerate(part["by_task"].items()):
            first = (" ".join(part["tasks"]), f"{part['wall_s']:.1f}") if k == 0 else ("", "")
            out.append(f"| {first[0]} | {first[1]} | {task} | {row['programs']} | {row['compile_s']:.1f} | "
                       f"{row['train_s']:.1f} |")
    whole = (f"{result['wall_s']:.1f} s, the sum of the parts" if result["wall_s"] is not None else
             "not yet measured: " + ", ".join(result["tasks_left"]) + " not timed")
    return title, [*out, "", f"The whole sweep: {whole}. Commands: "
                   + "; ".join(f"`{part['command']}`" for part in result["parts"]), ""]


def heads_check(result: dict) -> tuple[str, list[str]]:
    """(heading, table) of the heads' A/B: each side's env steps/s (median of its rounds) and their ratio."""
    title = (f"## {result['device_kind']}: {result['task']}, {result['algo']} d={result['depth']}, the heads as one "
             f"matmul or one by one ({result['num_envs']} envs x {result['seeds']} seeds; {_versions(result)})")
    sps = {name: float(np.median(rounds)) for name, rounds in result["sps"].items()}
    apart = sps["head_by_head"]
    out = ["| heads | env steps/s | / one by one | compiled in s |", "| --- | ---: | ---: | ---: |"]
    out += [f"| {name.replace('_', ' ')} | {count(value)} | {value / apart:.3f} | {result['compile_s'][name]:.1f} |"
            for name, value in sps.items()]
    return title, [*out, "", f"Command: `{result['command']}`", ""]


def line_search(result: dict) -> tuple[str, list[str]]:
    """(heading, table) of MJX's line search with its loop of fixed length and with the early stop, per task."""
    title = (f"## {result['device_kind']}: MJX's line search, its fixed loop or stopped with the batch's searches "
             f"({result['num_envs']} envs, {result['steps']} env steps per call; {_versions(result)})")
    out = ["| task | ls_iterations | MJX's loop, env steps/s | early stop | early stop / MJX's loop | final "
           "observations |", "| --- | ---: | ---: | ---: | ---: | --- |"]
    for task, row in result["tasks"].items():
        same = "bitwise equal" if row["bitwise_equal"] else "differ"
        out.append(f"| {task} | {row['ls_iterations']} | {count(row['fixed_sps'])} | {count(row['early_stop_sps'])} "
                   f"| {ratio(row['early_stop_sps'], row['fixed_sps'])} | {same} |")
    return title, [*out, "", f"Command: `{result['command']}`", ""]


SECTIONS = {"kernels": kernels, "study_run": study_run, "learning_check": learning_check, "gym_speed": gym_speed,
            "gym_agreement": gym_agreement, "gym_model_changes": gym_model_changes, "scaling": scaling,
            "paper_run": paper_run, "heads_check": heads_check, "line_search": line_search}


DETAILS_PAGE = "benchmarks-details.md"


def render(results_dir: str, words: dict) -> str:
    """The detailed page."""
    out = ["# Benchmarks in detail", "", "Written by `python bench/report.py` from `bench/results/*.json`; its words "
           "come from `bench/report.yaml`, its numbers from the results alone. The short page: "
           "[benchmarks.md](benchmarks.md).", ""]
    out += [words.get("method", "").strip(), ""]
    loaded = load_results(results_dir)
    if words.get("goals"):
        out += [words["goals"]["intro"].strip(), "", *goals(dict(loaded), words["goals"]["rows"])]
    for name, result in loaded:
        said = (words.get("runs") or {}).get(name, "").strip()
        section = SECTIONS.get(result.get("kind"))  # the throughput runs have no kind
        if section is not None:
            title, rows = section(result)
            out += [title, "", said, "", *rows]
            continue
        out += [heading(result), "", said, "", *table(result)]
        split = time_split(result)
        if split:
            out += ["Where the time goes:", "", *split]
    for key in ("levers", "many_gpus"):
        if words.get(key):
            out += [words[key].strip(), ""]
    return "\n".join(line for line in out).replace("\n\n\n", "\n\n").rstrip() + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", default=os.path.join(ROOT, "bench", "results"))
    parser.add_argument("--words", default=os.path.join(ROOT, "bench", "report.yaml"))
    parser.add_argument("--out", default=os.path.join(ROOT, "docs", "benchmarks.md"))
    args = parser.parse_args(argv)
    with open(args.words) as f:
        words = yaml.safe_load(f) or {}
    with open(args.out, "w") as f:
        f.write(render_cards(load_results(args.results), words.get("cards") or {}))
    with open(os.path.join(os.path.dirname(args.out), DETAILS_PAGE), "w") as f:
        f.write(render(args.results, words))
    figures = os.path.join(os.path.dirname(args.out), "figures")
    for _, result in load_results(args.results):
        if result.get("kind") == "scaling":
            os.makedirs(figures, exist_ok=True)
            draw_scaling(result, os.path.join(figures, scaling_figure_name(result)))
    print(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
