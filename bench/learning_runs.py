"""Run several `train.py` configurations at once (one process each) and print a table of their summaries.

The MJX simulator is latency-bound at the paper's 64 envs, so independent runs side by side on one GPU cost little
more wall time than one. Usage:
    python bench/learning_runs.py --out OUT --total_steps 1000000 --seeds 5 --configs configs/hopper_ppo2.yaml ...
Options it does not know (--FIELD VALUE) go to every run.
"""

import argparse
import json
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--configs", nargs="+", required=True, help="config files, one run each")
    parser.add_argument("--out", required=True, help="folder for the run directories and logs")
    parser.add_argument("--total_steps", default=None)
    parser.add_argument("--seeds", default="5")
    parser.add_argument("--eval_episodes", default="10")
    args, extra = parser.parse_known_args()
    os.makedirs(args.out, exist_ok=True)
    env = dict(os.environ, XLA_PYTHON_CLIENT_PREALLOCATE="false", PYTHONUNBUFFERED="1")
    procs = []
    start = time.time()
    for path in args.configs:
        name = os.path.splitext(os.path.basename(path))[0]
        cmd = [sys.executable, os.path.join(ROOT, "train.py"), "--config", path, "--seeds", args.seeds,
               "--eval_episodes", args.eval_episodes, "--run_dir", args.out, "--run_name", name,
               "--progress", "false", *extra]
        if args.total_steps:
            cmd += ["--total_steps", args.total_steps]
        log = open(os.path.join(args.out, f"{name}.log"), "w")  # noqa: SIM115 (closed after the process ends)
        procs.append((name, subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env), log))
    failed = 0
    print(f"{'run':<32} {'seeds':>5} {'steps':>9} {'return (train)':>20} {'return (eval)':>20} "
          f"{'compile_s':>9} {'train_s':>8} {'SPS':>9}")
    for name, proc, log in procs:
        proc.wait()
        log.close()
        summary_path = os.path.join(args.out, name, "summary.json")
        if proc.returncode or not os.path.exists(summary_path):
            failed += 1
            print(f"{name:<32} FAILED (exit {proc.returncode}); see {name}.log")
            continue
        with open(summary_path) as f:
            s = json.load(f)

        def pm(mean, std):
            return "n/a" if mean is None else f"{mean:9.1f} +- {std:7.1f}"

        print(f"{name:<32} {s['seeds']:>5} {s['env_steps']:>9} {pm(s['mean_return'], s['std_return']):>20} "
              f"{pm(s.get('eval_mean_return'), s.get('eval_std_return')):>20} {s['compile_s']:>9.1f} "
              f"{s['train_s']:>8.1f} {s['sps']:>9.0f}")
    print(f"all runs: {time.time() - start:.0f}s wall")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
