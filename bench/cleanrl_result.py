"""A result file (as the sweeps write them) from the stdout logs of CleanRL's own `ppo_continuous_action.py`, so
that CleanRL's PPO, run on the same machine, stands beside ours in the results page.

CleanRL prints `global_step=N, episodic_return=R` for every finished episode. A seed's final return is ours: the
mean return of the episodes that finished in the last 10 iterations (CleanRL's iteration: num_envs x num_steps
samples); its curve is the mean return per iteration.

    python bench/cleanrl_result.py --task gym/Swimmer-v4 --logs LOG_SEED1 LOG_SEED2 ... \\
        --command "python ppo_continuous_action.py --env-id Swimmer-v4 --seed S --no-cuda" \\
        --out results/cleanrl/gym-Swimmer-v4_ppo2_cleanrl.json
"""

from __future__ import annotations

import argparse
import json
import re
import sys

EPISODE = re.compile(r"global_step=(\d+), episodic_return=([-+\d.eE]+)")


def episodes(text: str) -> list[tuple[int, float]]:
    """(global step at the episode's end, its return) of every finished episode in a CleanRL log."""
    return [(int(step), float(value)) for step, value in EPISODE.findall(text)]


def seed_result(found: list[tuple[int, float]], total_steps: int, samples_per_iteration: int,
                last: int = 10) -> tuple[float, dict[str, list]]:
    """(final return, learning curve {env_steps, episode_return}) of one seed's episodes."""
    start = total_steps - last * samples_per_iteration
    final = [value for step, value in found if step > start]
    by_iteration: dict[int, list[float]] = {}
    for step, value in found:
        by_iteration.setdefault(-(-step // samples_per_iteration), []).append(value)
    curve = {"env_steps": [k * samples_per_iteration for k in sorted(by_iteration)],
             "episode_return": [sum(v) / len(v) for _, v in sorted(by_iteration.items())]}
    return sum(final) / len(final), curve


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", required=True, help="our name of the task CleanRL trained (gym/Swimmer-v4)")
    parser.add_argument("--logs", nargs="+", required=True, help="one stdout log per seed, in seed order")
    parser.add_argument("--command", required=True, help="the CleanRL command that wrote each log")
    parser.add_argument("--version", default="", help="CleanRL's commit or tag")
    parser.add_argument("--total_steps", type=int, default=1_000_000)
    parser.add_argument("--samples_per_iteration", type=int, default=2048)
    parser.add_argument("--out", required=True)
    args = parser.parse_args(argv)
    finals, curves = {}, {}
    for seed, path in enumerate(args.logs):
        with open(path) as f:
            found = episodes(f.read())
        if not found or found[-1][0] < args.total_steps - args.samples_per_iteration:
            print(f"error: {path} holds no complete run of {args.total_steps} steps.", file=sys.stderr)
            return 2
        finals[str(seed)], curves[str(seed)] = seed_result(found, args.total_steps, args.samples_per_iteration)
    result = {"task": args.task, "algo": "ppo2", "depth": None, "clipping": None, "network": "baselines",
              "num_envs": 1, "unroll_length": args.samples_per_iteration,
              "seeds": len(args.logs), "steps": args.total_steps, "final_return_by_seed": finals,
              "eval_return_by_seed": None, "curves": curves,
              "source": {"program": "CleanRL ppo_continuous_action.py", "version": args.version,
                         "command": args.command}}
    with open(args.out, "w") as f:
        json.dump(result, f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
