"""PPN's three heads as one matmul against the same heads one by one: steady training throughput of ant, PPN d=2,
both compiled in one process and timed in turn (three rounds of three calls of five iterations each).

The one-by-one side is a `PPNModel` subclass that restates `value` unchanged, which makes `heads` evaluate the
three heads one by one (the same parameters and values).

Usage (GPU):  python bench/heads_check.py --num_envs 4096 --seeds 1     # the throughput setting
              python bench/heads_check.py --num_envs 64 --seeds 15      # the paper setting
Writes <out>/<card>-ant-heads-<num_envs>x<seeds>.json and prints a table last.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import jax
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from throughput import card_name, compile_variant, steady_seconds  # noqa: E402

from ppn_jax import runlog, tasks  # noqa: E402
from ppn_jax.config import Config  # noqa: E402
from ppn_jax.networks import PPNModel, network_from_module  # noqa: E402
from ppn_jax.trainer import make_train  # noqa: E402


class HeadByHead(PPNModel):
    def value(self, s):  # PPNModel's own value head; a changed method makes `heads` evaluate the heads one by one
        return self.value_head(s)[..., 0]


def build(config: Config, network):
    trainer = make_train(config, network=network)
    keys = jax.vmap(jax.random.PRNGKey)(np.arange(config.seeds))
    return jax.vmap(trainer.train_chunk), jax.jit(jax.vmap(trainer.init))(keys)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--num_envs", type=int, default=4096)
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--out", default=os.path.join(ROOT, "bench", "results"))
    args = parser.parse_args()
    config = Config(task="ant", algo="ppn", depth=2, num_envs=args.num_envs, unroll_length=32, num_minibatches=32,
                    num_epochs=10, iterations_per_chunk=5, total_steps=1_000_000, seeds=args.seeds, progress=False)
    sides = {"one_matmul": None,
             "head_by_head": network_from_module(HeadByHead(action_size=tasks.make_env("ant").action_size))}
    compiled = {name: compile_variant(lambda network=network: build(config, network))
                for name, network in sides.items()}
    steps = config.iterations_per_chunk * config.batch_size * config.seeds
    sps: dict[str, list[float]] = {name: [] for name in sides}
    for _ in range(3):  # in turn, so that a drift of the card's clocks reaches both sides alike
        for name, (fn, arg, _) in compiled.items():
            sps[name].append(steps / steady_seconds(fn, arg, 3))
    result = {"kind": "heads_check", "card": card_name(), "device_kind": jax.devices()[0].device_kind,
              "versions": runlog.package_versions(), "task": "ant", "algo": "ppn", "depth": 2,
              "num_envs": args.num_envs, "seeds": args.seeds, "sps": sps,
              "compile_s": {name: round(c[2], 1) for name, c in compiled.items()},
              "command": f"python bench/heads_check.py --num_envs {args.num_envs} --seeds {args.seeds}"}
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, f"{result['card']}-ant-heads-{args.num_envs}x{args.seeds}.json")
    with open(path, "w") as f:
        json.dump(result, f, indent=2)
    one, apart = (float(np.median(sps[name])) for name in sides)
    print(f"| {args.num_envs} envs x {args.seeds} seeds | one matmul {one:,.0f} | one by one {apart:,.0f} | "
          f"ratio {one / apart:.3f} |\n{path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
