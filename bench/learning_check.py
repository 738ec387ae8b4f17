"""A lever that changes floating-point results, checked for what it learns: the same `train.py` command trained
with the code after and before the lever, the two run directories' summaries side by side in one result for
`bench/report.py`, which computes each task's means and Welch p.

Usage (the "after" and "before" run directories of each task, in pairs):
    python bench/learning_check.py --lever "the heads as one matmul" --labels "one matmul" "one by one" \
        --command "python train.py --task TASK --seeds 5 --total_steps STEPS --compilation_cache none" \
        --out bench/results/learning-check-heads.json AFTER_RUN_1 BEFORE_RUN_1 [AFTER_RUN_2 BEFORE_RUN_2 ...]
"""

from __future__ import annotations

import argparse
import json
import os
import sys

KEPT = ("task", "seeds", "env_steps", "final_return_by_seed", "eval_return_by_seed", "train_s", "device_kind",
        "versions")


def read_summary(run_dir: str) -> dict:
    """A finished run directory's summary.json, reduced to the fields a check compares."""
    path = os.path.join(run_dir, "summary.json")
    if not os.path.exists(path):
        raise SystemExit(f"{run_dir} holds no summary.json: not a finished run directory")
    with open(path) as f:
        summary = json.load(f)
    return {key: summary[key] for key in KEPT if key in summary}


def pair_up(after: dict, before: dict) -> dict:
    """One task's row: the same task, seeds and steps on both sides, or the check compares nothing."""
    for key in ("task", "seeds", "env_steps"):
        if after.get(key) != before.get(key):
            raise SystemExit(f"the two summaries differ in {key}: {after.get(key)!r} against {before.get(key)!r}")
    return {"task": after["task"], "seeds": after["seeds"], "env_steps": after["env_steps"],
            "after": after, "before": before}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lever", required=True, help="what the code after the lever changed")
    parser.add_argument("--labels", nargs=2, required=True, metavar=("AFTER", "BEFORE"))
    parser.add_argument("--command", required=True, help="the train.py command both sides ran")
    parser.add_argument("--out", required=True)
    parser.add_argument("run_dirs", nargs="+", help="finished run directories: after, before, per task")
    args = parser.parse_args(argv)
    if len(args.run_dirs) % 2:
        parser.error("run directories come in pairs: after, before")
    summaries = [read_summary(path) for path in args.run_dirs]
    record = {"kind": "learning_check", "lever": args.lever, "labels": args.labels, "command": args.command,
              "tasks": [pair_up(summaries[k], summaries[k + 1]) for k in range(0, len(summaries), 2)]}
    with open(args.out, "w") as f:
        json.dump(record, f, indent=1)
        f.write("\n")
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
