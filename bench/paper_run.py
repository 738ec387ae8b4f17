"""The paper's study as a user runs it: one `train.py` command of the paper's size (15 seeds x 1M steps, PPN d=2,
the final evaluation on) timed end to end from a fresh compilation cache, then a short start of the same program
from the cache it left (the cached start).

Each start runs as its own process, as a user's would, so the wall time counts the imports, the task's build,
every compile, training, the evaluation and the run directory's files. Writes
<out>/<card>-<task>-paper-run<-tag>.json (the wall time of each start and its run's summary.json: compile_s and
its parts, train_s, eval_s, env steps per second) and prints a table last; `python bench/report.py` shows it.
Usage (GPU):  python bench/paper_run.py --task ant
              XLA_FLAGS=... python bench/paper_run.py --task ant --tag NAME   # kept apart, XLA_FLAGS recorded
              python bench/paper_run.py --task ant --in_turn --tag in-turn     # and a fresh start without overlap
Smoke (CPU):  python bench/paper_run.py --task toy_balance --seeds 2 --total_steps 4096 --cached_steps 2048 \
                  --out /tmp/bench -- --num_envs 16 --num_minibatches 4
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import subprocess
import sys
import tempfile
import time

import jax

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from throughput import card_name, given_xla_flags  # noqa: E402

SUMMARY_FIELDS = ("compile_s", "compile_parts_s", "train_s", "eval_s", "sps", "env_steps",
                  "eval_mean_return", "versions")


def timed_start(name: str, arguments: list[str], scratch: str, in_turn: bool = False) -> dict:
    """Runs `train.py ARGUMENTS` into a run directory of its own under `scratch`; its wall time and summary.
    in_turn: with the final evaluation's compile on the main thread, not beside training (bench/in_turn.py)."""
    run_root = os.path.join(scratch, "runs")
    wrapper = [os.path.join(ROOT, "bench", "in_turn.py")] if in_turn else []
    command = [sys.executable, *wrapper, os.path.join(ROOT, "train.py"), *arguments, "--run_dir", run_root,
               "--run_name", name, "--progress", "false"]
    start = time.time()
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    wall_s = time.time() - start
    if done.returncode != 0:
        sys.stderr.write(done.stderr[-4000:])
        raise SystemExit(f"{name}: train.py exited with {done.returncode}")
    (summary_path,) = glob.glob(os.path.join(run_root, name, "summary.json"))
    with open(summary_path) as f:
        summary = json.load(f)
    print(f"{name}: wall {wall_s:.1f}s, compiled in {summary['compile_s']:.1f}s", file=sys.stderr)
    shown = [a.replace(scratch, "FOLDER") for a in arguments]  # a temporary folder's name says nothing to a reader
    launcher = ["python", "bench/in_turn.py", "train.py"] if in_turn else ["python", "train.py"]
    return {"wall_s": round(wall_s, 2), "command": " ".join([*launcher, *shown]),
            **{field: summary.get(field) for field in SUMMARY_FIELDS}}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", default="ant")
    parser.add_argument("--algo", default="ppn")
    parser.add_argument("--depth", type=int, default=2)
    parser.add_argument("--seeds", type=int, default=15)
    parser.add_argument("--total_steps", type=int, default=1_000_000)
    parser.add_argument("--cached_steps", type=int, default=20_480, help="the cached start's run length")
    parser.add_argument("--eval_episodes", type=int, default=10)
    parser.add_argument("--tag", default="", help="a name for this run's result file (for example an XLA flag)")
    parser.add_argument("--in_turn", action="store_true",
                        help="also time a fresh start from an empty cache of its own with the final evaluation's "
                        "compile on the main thread: what compiling it beside training saves")
    parser.add_argument("--out", default=os.path.join(ROOT, "bench", "results"))
    parser.add_argument("extra", nargs="*", help="after --: more train.py options, for both starts")
    args = parser.parse_args()
    common = ["--task", args.task, "--algo", args.algo, "--depth", str(args.depth), "--seeds", str(args.seeds),
              "--eval_episodes", str(args.eval_episodes), *args.extra]
    with tempfile.TemporaryDirectory() as scratch:
        cache = ["--compilation_cache", os.path.join(scratch, "cache")]
        fresh = timed_start("fresh", [*common, "--total_steps", str(args.total_steps), *cache], scratch)
        cached = timed_start("cached", [*common, "--total_steps", str(args.cached_steps), *cache], scratch)
        starts = {"fresh": fresh, "cached": cached}
        if args.in_turn:
            own_cache = ["--compilation_cache", os.path.join(scratch, "cache_in_turn")]
            starts["fresh_in_turn"] = timed_start("fresh_in_turn", [*common, "--total_steps", str(args.total_steps),
                                                                    *own_cache], scratch, in_turn=True)
    result = {"kind": "paper_run", "card": card_name(), "device_kind": jax.devices()[0].device_kind,
              "jax_version": jax.__version__, "task": args.task, "algo": args.algo, "depth": args.depth,
              "seeds": args.seeds, "total_steps": args.total_steps, "xla_flags": given_xla_flags(),
              "starts": starts}
    os.makedirs(args.out, exist_ok=True)
    tag = f"-{args.tag}" if args.tag else ""
    path = os.path.join(args.out, f"{result['card']}-{args.task}-paper-run{tag}.json")
    with open(path, "w") as f:
        json.dump(result, f, indent=2)
    print(f"\n{result['device_kind']}, jax {jax.__version__}: {args.task}, {args.algo} d={args.depth}, "
          f"{args.seeds} seeds" + (f", XLA_FLAGS={result['xla_flags']}" if result["xla_flags"] else ""))
    print("| start | steps per seed | wall s | compile s | train s | eval s |")
    for name, start in result["starts"].items():
        print(f"| {name} | {start['env_steps']:,} | {start['wall_s']:.1f} | {start['compile_s']:.1f} | "
              f"{start['train_s']:.1f} | {start['eval_s'] or 0:.1f} |")
    if args.in_turn:
        in_turn_s = starts["fresh_in_turn"]["wall_s"]
        saved = in_turn_s - fresh["wall_s"]
        print(f"compiling the evaluation beside training saves {saved:.1f} s of the fresh start's {in_turn_s:.1f} s "
              f"without it ({100 * saved / in_turn_s:.1f}%)")
    print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
