"""Kernels per loop body of the compiled training iteration, read off its optimized HLO.

Training is bound by the number of kernels a GPU launches, so this counts them where they repeat: in each rollout
step, each epoch and each minibatch step of one iteration (`trainer.iteration`, vmapped over the seeds, compiled
for this machine's first device). A kernel is an instruction of a loop's body that the backend runs as one launch:
a fusion, a library call (`custom-call`: cuBLAS, cuDNN, a Triton GEMM), or an unfused op such as a copy, sort or
scatter; parameters, tuples, constants, bitcasts and control flow are not kernels, and a fusion counts once however
many ops it holds. Calls and conditionals are followed (a conditional counts its largest branch); while loops
inside a body are reported as loops of their own. A loop whose trip count XLA cannot prove (MJX's constraint solver,
which stops at its tolerance) is listed with its body's count and left out of the totals, which then are a lower
bound.

Usage:  python bench/kernels.py --task ant --algo ppn --depth 2 --seeds 15 [--out bench/results]
Smoke (CPU):  python bench/kernels.py --task toy_balance --num_envs 8 --seeds 2 --num_minibatches 4
Prints one line per loop (role, trip count, kernels per pass, the op names that dominate) and the totals per
iteration; with --out writes <out>/kernels-<card>-<task>-<algo>[-d<depth>].json.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import re
import sys
from typing import Any

import jax
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from ppn_jax import Config, make_train  # noqa: E402

NOT_KERNELS = {"parameter", "get-tuple-element", "tuple", "constant", "bitcast", "while", "call", "conditional",
               "after-all", "add-dependency", "opt-barrier", "partition-id", "replica-id", "domain"}
HEADER = re.compile(r"^(?:ENTRY )?%(\S+) \(.*\) -> .*\{$")
INSTRUCTION = re.compile(r"^\s*(?:ROOT )?%(\S+) = .+? ([a-z][a-z0-9\-]*)\((.*)$")
TRIP_COUNT = re.compile(r'"known_trip_count":\{"n":"(\d+)"\}')


def computations(hlo: str) -> tuple[dict[str, list[tuple[str, str, str]]], str]:
    """{computation name: [(instruction name, opcode, rest of line)]} of an HLO module's text, and the entry's
    name."""
    found: dict[str, list[tuple[str, str, str]]] = {}
    entry, current = "", None
    for line in hlo.splitlines():
        header = HEADER.match(line)
        if header:
            current = found.setdefault(header.group(1), [])
            entry = header.group(1) if line.startswith("ENTRY") else entry
        elif line == "}":
            current = None
        elif current is not None:
            instruction = INSTRUCTION.match(line)
            if instruction:
                current.append(instruction.groups())
    return found, entry


def _op_name(name: str, opcode: str, rest: str) -> str:
    if opcode == "custom-call":
        target = re.search(r'custom_call_target="([^"]+)"', rest)
        return f"custom-call {target.group(1) if target else ''}".strip()
    return re.sub(r"\.\d+$", "", name)


def _body(comps: dict, name: str) -> tuple[collections.Counter, list[dict[str, Any]]]:
    """(kernel op names, loops) of one execution of computation `name`, through its calls and conditionals."""
    ops: collections.Counter = collections.Counter()
    loops = []
    for inst, opcode, rest in comps[name]:
        if opcode == "while":
            body = re.search(r"body=%([^\s,]+)", rest).group(1)
            trip = TRIP_COUNT.search(rest)
            inner_ops, inner_loops = _body(comps, body)
            loops.append({"trip_count": int(trip.group(1)) if trip else None, "ops": inner_ops,
                          "loops": inner_loops})
        elif opcode == "call":
            inner_ops, inner_loops = _body(comps, re.search(r"to_apply=%([^\s,]+)", rest).group(1))
            ops.update(inner_ops)
            loops += inner_loops
        elif opcode == "conditional":
            branches = re.search(r"branch_computations=\{([^}]*)\}", rest)
            names = ([b.strip().lstrip("%") for b in branches.group(1).split(",")] if branches else
                     re.findall(r"(?:true|false)_computation=%([^\s,]+)", rest))
            largest = max((_body(comps, b) for b in names), key=lambda b: sum(b[0].values()))
            ops.update(largest[0])
            loops += largest[1]
        elif opcode not in NOT_KERNELS:
            ops[_op_name(inst, opcode, rest)] += 1
    return ops, loops


def per_pass(loop: dict[str, Any]) -> int:
    """Kernels of one pass through a loop's body, its inner loops of known trip count included."""
    return sum(loop["ops"].values()) + sum(inner["trip_count"] * per_pass(inner) for inner in loop["loops"]
                                           if inner["trip_count"] is not None)


def _name_inner(loops: list[dict[str, Any]]) -> None:
    for loop in loops:
        loop.setdefault("role", f"loop of {loop['trip_count']}" if loop["trip_count"] else "data-dependent loop")
        _name_inner(loop["loops"])


def name_loops(loops: list[dict[str, Any]], config: Config) -> None:
    """Label the iteration's loops: the epoch loop holds the minibatch loop; of the loops over unroll_length steps
    the largest is the rollout (the others are scans over the segment's steps, such as GAE's); the rest are named
    by their trip count (or as data-dependent)."""
    for loop in loops:
        minibatch = [inner for inner in loop["loops"] if inner["trip_count"] == config.num_minibatches]
        if loop["trip_count"] == config.num_epochs and minibatch:
            loop["role"] = "epoch"
            minibatch[0]["role"] = "minibatch step"
    steps = [loop for loop in loops if loop["trip_count"] == config.unroll_length and "role" not in loop]
    for loop in steps:
        loop["role"] = "rollout step" if loop is max(steps, key=per_pass) else "scan over steps"
    _name_inner(loops)


def count(hlo: str, config: Config) -> dict[str, Any]:
    """Kernel counts of a compiled iteration's HLO text: per iteration, and per loop with its role, trip count,
    kernels per pass and its five most frequent op names."""
    comps, entry = computations(hlo)
    ops, loops = _body(comps, entry)
    name_loops(loops, config)

    def summary(loop: dict[str, Any]) -> dict[str, Any]:
        return {"role": loop["role"], "trip_count": loop["trip_count"], "kernels_per_pass": per_pass(loop),
                "kernels_in_body": sum(loop["ops"].values()), "top_ops": loop["ops"].most_common(5),
                "loops": [summary(inner) for inner in loop["loops"]]}

    per_iteration = sum(ops.values()) + sum(loop["trip_count"] * per_pass(loop) for loop in loops
                                            if loop["trip_count"] is not None)
    return {"kernels_per_iteration": per_iteration, "kernels_outside_loops": sum(ops.values()),
            "loops": [summary(loop) for loop in loops]}


def iteration_hlo(config: Config) -> str:
    """The optimized HLO text of one training iteration of `config.seeds` vmapped agents, on the first device."""
    trainer = make_train(config)
    keys = jax.vmap(jax.random.PRNGKey)(np.arange(config.seeds))
    state = jax.eval_shape(jax.vmap(trainer.init), keys)
    return jax.jit(jax.vmap(trainer.iteration)).lower(state).compile().as_text()


def print_loops(loops: list[dict[str, Any]], indent: int = 0) -> None:
    for loop in loops:
        trip = loop["trip_count"] if loop["trip_count"] is not None else "?"
        top = ", ".join(f"{name} {n}" for name, n in loop["top_ops"])
        print(f"{'  ' * indent}{loop['role']:<20} x{trip:<5} {loop['kernels_per_pass']:>6} kernels per pass "
              f"({loop['kernels_in_body']} in its body: {top})")
        print_loops(loop["loops"], indent + 1)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", default="ant")
    parser.add_argument("--algo", choices=("ppo2", "ppn"), default="ppn")
    parser.add_argument("--depth", type=int, default=2)
    parser.add_argument("--seeds", type=int, default=15)
    parser.add_argument("--num_envs", type=int, default=64)
    parser.add_argument("--num_minibatches", type=int, default=32)
    parser.add_argument("--out", default=None, help="folder for the JSON record")
    args = parser.parse_args()
    config = Config(task=args.task, algo=args.algo, depth=args.depth if args.algo == "ppn" else None,
                    seeds=args.seeds, num_envs=args.num_envs, num_minibatches=args.num_minibatches)
    counts = count(iteration_hlo(config), config)
    device = jax.devices()[0]
    record = {"kind": "kernels", "card": device.device_kind, "platform": device.platform,
              "jax_version": jax.__version__, "task": args.task, "algo": args.algo, "depth": config.depth,
              "seeds": args.seeds,
              "num_envs": args.num_envs, "unroll_length": config.unroll_length,
              "num_minibatches": args.num_minibatches, "num_epochs": config.num_epochs, **counts}
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        name = f"kernels-{device.device_kind.replace(' ', '_')}-{args.task.replace('/', '-').replace(':', '-')}-" \
               f"{args.algo}" + (f"-d{config.depth}" if config.depth else "") + ".json"
        with open(os.path.join(args.out, name), "w") as f:
            json.dump(record, f, indent=1)
    print(f"{args.task}, {args.algo}" + (f" d={config.depth}" if config.depth else "")
          + f", {args.seeds} seeds x {args.num_envs} envs, on {device.device_kind} (jax {jax.__version__}):")
    print_loops(counts["loops"])
    print(f"kernels per iteration: {counts['kernels_per_iteration']} "
          f"({counts['kernels_outside_loops']} outside loops; data-dependent loops not counted)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
