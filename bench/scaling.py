"""How cost grows with work: env steps per second of the raw simulator, our PPO2 and our PPN d=2, against the
number of envs (one seed) and against the number of vmapped seeds (64 envs each), in one process on one card.

Every program compiles first, all concurrently, then each is timed in turn (one warm-up call, then `--calls` calls
of `--iterations` iterations; the raw simulator steps 100 times per call); env steps count every agent's steps.
Writes <out>/<card>-<task>-scaling.json after each measurement (a run cut short keeps what it measured), prints a
table last; `python bench/report.py` draws docs/figures/<card>-<task>-scaling.png from it.
Usage (GPU):  python bench/scaling.py --task ant
Smoke (CPU):  python bench/scaling.py --task toy_balance --num_envs 8 16 --seeds 1 2 --iterations 1 --calls 1 \
                  --num_minibatches 4 --epochs 1 --out /tmp/bench
"""

from __future__ import annotations

import argparse
import concurrent.futures
import functools
import json
import os
import sys
import time

import jax

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from throughput import card_name, compile_variant, ours, raw_simulator, steady_seconds  # noqa: E402

from ppn_jax import Config, tasks  # noqa: E402

RAW_STEPS = 100
ALGOS = {"ppo2": dict(algo="ppo2"), "ppn_d2": dict(algo="ppn", depth=2)}
PER_SEED_ENVS = 64  # the paper's envs per agent, for the seeds axis


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", default="ant")
    parser.add_argument("--num_envs", type=int, nargs="+", default=[64, 256, 1024, 4096, 16384],
                        help="the envs axis (one seed)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 4, 16, 64],
                        help=f"the seeds axis ({PER_SEED_ENVS} envs each)")
    parser.add_argument("--unroll_length", type=int, default=32)
    parser.add_argument("--num_minibatches", type=int, default=32)
    parser.add_argument("--epochs", type=int, default=10)
    parser.add_argument("--iterations", type=int, default=3, help="iterations per timed call")
    parser.add_argument("--calls", type=int, default=2, help="timed calls per program")
    parser.add_argument("--out", default=os.path.join(ROOT, "bench", "results"))
    args = parser.parse_args()
    env = tasks.make_env(args.task)
    points = {("envs", n): (n, 1) for n in args.num_envs}
    points.update({("seeds", s): (PER_SEED_ENVS, s) for s in args.seeds})
    # one program per distinct shape: the seeds axis's 1 x 64 envs is the envs axis's 64, and the raw simulator
    # steps 16 x 64 envs as it steps 1024
    programs, steps, uses = {}, {}, {}
    for (axis, x), (num_envs, seeds) in points.items():
        raw_key = ("raw", num_envs * seeds)
        programs[raw_key] = functools.partial(raw_simulator, env, num_envs * seeds, RAW_STEPS)
        steps[raw_key] = num_envs * seeds * RAW_STEPS
        uses[(axis, x, "raw")] = raw_key
        for name, fields in ALGOS.items():
            key = (name, num_envs, seeds)
            config = Config(task=args.task, num_envs=num_envs, seeds=seeds, unroll_length=args.unroll_length,
                            num_minibatches=args.num_minibatches, num_epochs=args.epochs,
                            iterations_per_chunk=args.iterations, total_steps=1_000_000, progress=False, **fields)
            programs[key] = functools.partial(ours, config)
            steps[key] = args.iterations * num_envs * args.unroll_length * seeds
            uses[(axis, x, name)] = key
    start = time.time()
    with concurrent.futures.ThreadPoolExecutor(len(programs)) as pool:
        compiled = dict(zip(programs, pool.map(compile_variant, programs.values()), strict=True))
    result = {"kind": "scaling", "card": card_name(), "device_kind": jax.devices()[0].device_kind,
              "jax_version": jax.__version__, "task": args.task, "unroll_length": args.unroll_length,
              "num_minibatches": args.num_minibatches, "epochs": args.epochs, "per_seed_envs": PER_SEED_ENVS,
              "compile_wall_s": time.time() - start, "sps": {"envs": {}, "seeds": {}}}
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, f"{result['card']}-{args.task}-scaling.json")
    for key, (fn, arg, _) in compiled.items():
        sps = steps[key] / steady_seconds(fn, arg, args.calls)
        for (axis, x, name), used in uses.items():
            if used == key:
                result["sps"][axis].setdefault(name, {})[str(x)] = sps
                print(f"{axis}={x} {name}: {sps:.0f} env steps/s", file=sys.stderr, flush=True)
        with open(path, "w") as f:
            json.dump(result, f, indent=2)

    print(f"\n{result['device_kind']}, jax {jax.__version__}, {args.task}: wrote {path}")
    for axis, xs in (("envs", args.num_envs), ("seeds", args.seeds)):
        print(f"{axis:>8} " + " ".join(f"{name:>12}" for name in ("raw", *ALGOS)))
        for x in xs:
            print(f"{x:>8} " + " ".join(f"{result['sps'][axis][name][str(x)]:12.0f}" for name in ("raw", *ALGOS)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
