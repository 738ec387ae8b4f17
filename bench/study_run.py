"""A sweep timed as a user runs it: `python -m ppn_jax.sweep SPEC` from an empty compilation cache and empty
results and run folders, wall time end to end (imports, every compile, training, evaluations, files).

Where one sitting cannot hold the whole sweep, `--tasks` times a part: the spec's runs of those tasks, as one sweep
process. Parts timed on the same card merge into one result file; its `wall_s` is their sum once every task of the
spec has been timed (each part pays its own process start and imports, a few seconds, which one process would pay
once). A part that names a task timed before replaces the part that held it.

Usage (GPU):  python bench/study_run.py configs/sweeps/baseline.yaml                          # the whole study
              python bench/study_run.py configs/sweeps/baseline.yaml --tasks hopper walker2d  # a part
Smoke (CPU):  python bench/study_run.py configs/sweeps/smoke.yaml --out /tmp/bench
Writes <out>/<card>-<sweep name>-sweep.json and prints a table last; `python bench/report.py` shows it.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import jax

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from throughput import card_name  # noqa: E402

from ppn_jax import runlog, specs  # noqa: E402


def task_programs(results: list[dict]) -> dict[str, dict]:
    """{task: {"programs": n, "compile_s": s, "train_s": s}} of a part's result files: runs that shared a program
    report its times each, so each program counts once."""
    out: dict[str, dict] = {}
    seen: set[frozenset] = set()
    for result in results:
        summary = result["summary"]
        program = frozenset([summary["run_dir"], *(summary.get("shared_program_with") or [])])
        if program in seen:
            continue
        seen.add(program)
        row = out.setdefault(result["task"], {"programs": 0, "compile_s": 0.0, "train_s": 0.0})
        row["programs"] += 1
        row["compile_s"] = round(row["compile_s"] + summary["compile_s"], 2)
        row["train_s"] = round(row["train_s"] + summary["train_s"], 2)
    return out


def merge(earlier: dict | None, part: dict, all_tasks: list[str], header: dict) -> dict:
    """The result file after adding `part` ({"tasks": [...], "wall_s": s, ...}): earlier parts of the same card
    and sweep kept unless they share a task with it; `wall_s` the parts' sum once they cover `all_tasks`."""
    same = earlier is not None and all(earlier.get(k) == header[k] for k in ("device_kind", "sweep"))
    parts = [p for p in (earlier["parts"] if same else []) if not set(p["tasks"]) & set(part["tasks"])]
    parts.append(part)
    covered = {task for p in parts for task in p["tasks"]}
    whole = covered >= set(all_tasks)
    return {**header, "tasks": all_tasks, "parts": parts,
            "wall_s": round(sum(p["wall_s"] for p in parts), 2) if whole else None,
            "tasks_left": [task for task in all_tasks if task not in covered]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("spec", help="a sweep spec, e.g. configs/sweeps/baseline.yaml")
    parser.add_argument("--tasks", nargs="+", default=None, help="time only these tasks' runs (a part)")
    parser.add_argument("--out", default=os.path.join(ROOT, "bench", "results"))
    args = parser.parse_args()
    spec, configs = specs.load_spec(args.spec)
    all_tasks = list(dict.fromkeys(c.task for c in configs))
    tasks = args.tasks or all_tasks
    unknown = sorted(set(tasks) - set(all_tasks))
    if unknown:
        parser.error(f"{unknown[0]} is not a task of {args.spec}; its tasks are {', '.join(all_tasks)}")
    names = [c.run_name for c in configs if c.task in tasks]
    with tempfile.TemporaryDirectory() as scratch:
        command = [sys.executable, "-m", "ppn_jax.sweep", args.spec, "--results", os.path.join(scratch, "results"),
                   "--runs_dir", os.path.join(scratch, "runs"), *(["--only", *names] if args.tasks else [])]
        environment = {**os.environ, "JAX_COMPILATION_CACHE_DIR": os.path.join(scratch, "cache"),
                       "PYTHONPATH": os.pathsep.join(filter(None, [ROOT, os.environ.get("PYTHONPATH")]))}
        start = time.time()
        # The sweep's own output passes through, so that a part cut short still shows how far it came.
        done = subprocess.run(command, check=False, env=environment, cwd=ROOT)
        wall_s = time.time() - start
        if done.returncode != 0:
            raise SystemExit(f"the sweep exited with {done.returncode}")
        results = []
        for name in names:
            with open(os.path.join(scratch, "results", spec["name"], f"{name}.json")) as f:
                results.append(json.load(f))
    shown = ["python -m ppn_jax.sweep", args.spec, *(["--only", *names] if args.tasks else [])]
    part = {"tasks": tasks, "wall_s": round(wall_s, 2), "command": " ".join(shown), "by_task": task_programs(results)}
    header = {"kind": "study_run", "card": card_name(), "device_kind": jax.devices()[0].device_kind,
              "jax_version": jax.__version__, "versions": runlog.package_versions(), "sweep": spec["name"]}
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, f"{header['card']}-{spec['name']}-sweep.json")
    earlier = None
    if os.path.exists(path):
        with open(path) as f:
            earlier = json.load(f)
    result = merge(earlier, part, all_tasks, header)
    with open(path, "w") as f:
        json.dump(result, f, indent=2)
    print(f"\n{header['device_kind']}, jax {jax.__version__}: the {spec['name']} sweep, this part {wall_s:.1f} s")
    print("| task | programs | compile s | train s |")
    for task, row in part["by_task"].items():
        print(f"| {task} | {row['programs']} | {row['compile_s']:.1f} | {row['train_s']:.1f} |")
    whole = "not yet: " + ", ".join(result["tasks_left"]) + " left" if result["wall_s"] is None else \
        f"{result['wall_s']:.1f} s"
    print(f"the whole sweep: {whole}\n{path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
