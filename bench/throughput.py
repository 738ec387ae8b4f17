"""Throughput of the raw MJX simulator, our PPO2, our PPN at several depths, and brax's PPO, in one process.

All variants compile first, concurrently in threads (each one's compile seconds are measured under that sharing of
the CPU; `compile_wall_s` is the whole phase), then each in turn runs one warm-up call and is timed over `--calls`
calls; env steps per second count every agent's steps (seeds x envs). "ppo2, 1 epoch" runs one epoch instead of K,
so the difference to ppo2 is what K - 1 epochs of updates cost; "ppo2, seg. resets" makes fresh reset states once per
segment (`reset_states: per_segment`) instead of every step; "by index" rows gather each minibatch by index
(`minibatch_gather: index`) instead of permuting a copy of the batch each epoch. Ratios are against the raw
simulator and against brax's PPO of the same run. Settings:
  paper:      64 envs x 32 steps (2048 samples per iteration), 15 seeds vmapped in one program;
  throughput: 4096 envs x 32 steps, one seed.
Usage (GPU):  python bench/throughput.py --task ant --setting throughput
Smoke (CPU):  python bench/throughput.py --task inverted_pendulum --setting paper --num_envs 8 --seeds 2 --calls 1 \
                  --iterations 1 --depths 1 2 --out /tmp/bench
Writes <out>/<card>-<task>-<setting>.json and prints a table last.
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
import jax.numpy as jnp
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from ppn_jax import Config, envs, make_train, parallel, tasks  # noqa: E402
from ppn_jax.process import CPU_SCHEDULER_FLAG  # noqa: E402

SETTINGS = {"paper": dict(num_envs=64, seeds=15), "throughput": dict(num_envs=4096, seeds=1)}


def given_xla_flags() -> str:
    """XLA_FLAGS as the user set them: without the CPU scheduler flag that ppn_jax adds to every run
    (`prepare_process`)."""
    return " ".join(f for f in os.environ.get("XLA_FLAGS", "").split() if not f.startswith(CPU_SCHEDULER_FLAG))


def card_name() -> str:
    kind = jax.devices()[0].device_kind.lower()
    for name in ("h200", "h100", "a100", "l4", "t4"):
        if name in kind:
            return name
    return jax.devices()[0].platform


def peak_memory() -> int | None:
    stats = jax.devices()[0].memory_stats() or {}
    return stats.get("peak_bytes_in_use")


def compile_variant(build):
    """(compiled function, its argument, compile seconds) of `build() -> (fn, arg)`; runs in a worker thread, so
    all variants compile concurrently (XLA releases the GIL) and the wall time is the slowest one's."""
    start = time.time()
    fn, arg = build()
    compiled = jax.jit(fn).lower(arg).compile()
    return compiled, arg, time.time() - start


def steady_seconds(compiled, arg, calls: int) -> float:
    """Seconds per call after one warm-up call, all outputs kept so that XLA cannot drop work."""
    jax.block_until_ready(compiled(arg))
    start = time.time()
    for _ in range(calls):
        out = compiled(arg)
    jax.block_until_ready(out)
    return (time.time() - start) / calls


def raw_simulator(env, total_envs: int, steps: int):
    """(function, its argument) of the raw simulator: `steps` vectorised steps of `env` (an environment object)
    with random actions in [-1, 1] over `total_envs` envs, in one scan from reset states."""
    state = envs.reset(env, jax.random.PRNGKey(0), total_envs)

    def rollout(state):
        def one_step(state, key):
            action = jax.random.uniform(key, (total_envs, env.action_size), minval=-1.0, maxval=1.0)
            return jax.vmap(env.step)(state, action), None

        state, _ = jax.lax.scan(one_step, state, jax.random.split(jax.random.PRNGKey(1), steps))
        return state.obs

    return rollout, state.inner


def ours(config: Config):
    """Build one training chunk of `config.seeds` vmapped agents, laid out over devices as `config.parallel` says
    (jit follows the placed state's shardings)."""
    trainer = make_train(config)
    keys = jax.vmap(jax.random.PRNGKey)(np.arange(config.seeds))
    layout = parallel.plan(config, config.seeds)
    return jax.vmap(trainer.train_chunk), parallel.place(layout, jax.jit(jax.vmap(trainer.init))(keys))


def brax_ppo(task: str, num_envs: int, unroll_length: int, num_minibatches: int, epochs: int, iterations: int):
    """brax's PPO at our sizes (one seed): its own 'training/sps' of the last of four epochs (the first ones compile,
    and brax compiles again once its env state loses weak types)."""
    from brax import envs as brax_envs
    from brax.training.agents.ppo import networks as ppo_networks
    from brax.training.agents.ppo import train as ppo

    # brax 0.14.2 calls jax.device_put_replicated, which jax removed; a stand-in for this script only.
    if not hasattr(jax, "device_put_replicated"):
        jax.device_put_replicated = lambda x, devices: jax.tree.map(
            lambda a: jnp.stack([jnp.asarray(a)] * len(devices)), x)
    env = tasks.make_env(task) if task == "swimmer" else brax_envs.get_environment(task, backend="mjx")
    samples = num_envs * unroll_length
    metrics = []
    start = time.time()
    ppo.train(
        environment=env, num_timesteps=5 * iterations * samples, num_envs=num_envs, episode_length=1000,
        unroll_length=unroll_length, batch_size=samples // unroll_length // num_minibatches,
        num_minibatches=num_minibatches, num_updates_per_batch=epochs, learning_rate=3e-4, entropy_cost=0.0,
        discounting=0.99, gae_lambda=0.95, clipping_epsilon=0.2, max_grad_norm=0.5, normalize_observations=True,
        network_factory=functools.partial(ppo_networks.make_ppo_networks, policy_hidden_layer_sizes=(128, 128),
                                          value_hidden_layer_sizes=(128, 128)),
        num_evals=5, num_eval_envs=8, run_evals=False, progress_fn=lambda step, m: metrics.append(dict(m)),
    )
    total_s = time.time() - start
    sps = [float(m["training/sps"]) for m in metrics if "training/sps" in m]
    print(f"brax ppo: training/sps per epoch {sps}", file=sys.stderr)
    return total_s, (sps[-1] if sps else None)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", default="ant")
    parser.add_argument("--setting", choices=sorted(SETTINGS), default="throughput")
    parser.add_argument("--num_envs", type=int, default=None, help="override the setting's envs per agent")
    parser.add_argument("--seeds", type=int, default=None, help="override the setting's seeds")
    parser.add_argument("--unroll_length", type=int, default=32)
    parser.add_argument("--num_minibatches", type=int, default=32)
    parser.add_argument("--epochs", type=int, default=10)
    parser.add_argument("--iterations", type=int, default=5, help="iterations per timed call")
    parser.add_argument("--calls", type=int, default=3, help="timed calls per variant")
    parser.add_argument("--depths", type=int, nargs="+", default=[1, 2, 5, 10])
    parser.add_argument("--scanned_depths", type=int, nargs="*", default=[2, 10],
                        help="PPN depths also timed with unroll_depth false (the loss's depth rollout as a loop)")
    parser.add_argument("--gathered_depths", type=int, nargs="*", default=[2, 10],
                        help="PPN depths also timed with minibatch_gather index (PPO2 always is)")
    parser.add_argument("--bfloat16_depths", type=int, nargs="*", default=[2],
                        help="PPN depths also timed with network_dtype bfloat16 (PPO2 always is)")
    parser.add_argument("--no_brax", action="store_true", help="skip brax's PPO")
    parser.add_argument("--without", nargs="*", default=[], choices=("ppo2_1_epoch", "ppo2_segment_resets",
                                                                       "ppo2_index_gather", "ppo2_bfloat16"),
                        help="PPO2 variants not to time (the raw simulator and ppo2 itself, which the ratios need, "
                        "always are)")
    parser.add_argument("--parallel", default="auto", help="our trainer's layout over devices (config field)")
    parser.add_argument("--num_devices", type=int, default=1,
                        help="devices for our trainer (0: all); the raw simulator and brax's PPO use one")
    parser.add_argument("--tag", default="",
                        help="a suffix for the result's file name, for a run under other XLA_FLAGS (which it records)")
    parser.add_argument("--out", default=os.path.join(ROOT, "bench", "results"))
    args = parser.parse_args()
    setting = dict(SETTINGS[args.setting])
    num_envs = args.num_envs or setting["num_envs"]
    seeds = args.seeds or setting["seeds"]
    base = Config(task=args.task, num_envs=num_envs, unroll_length=args.unroll_length,
                  num_minibatches=args.num_minibatches, num_epochs=args.epochs, iterations_per_chunk=args.iterations,
                  total_steps=1_000_000, seeds=seeds, progress=False, parallel=args.parallel,
                  num_devices=args.num_devices)

    result = {"card": card_name(), "device_kind": jax.devices()[0].device_kind, "jax_version": jax.__version__,
              "xla_flags": given_xla_flags(),
              "task": args.task, "setting": args.setting, "num_envs": num_envs, "unroll_length": args.unroll_length,
              "num_minibatches": args.num_minibatches, "epochs": args.epochs, "seeds": seeds,
              "layout": parallel.plan(base, seeds).describe(), "compile_s": {}}
    raw_steps = 100
    variants = {"raw_env": functools.partial(raw_simulator, tasks.make_env(args.task), num_envs * seeds, raw_steps),
                "ppo2": functools.partial(ours, base.replace(algo="ppo2"))}
    # One epoch instead of K: the difference to ppo2 is the cost of K - 1 epochs of updates.
    variants["ppo2_1_epoch"] = functools.partial(ours, base.replace(algo="ppo2", num_epochs=1))
    # Fresh reset states once per segment instead of every step: the difference is what the per-step resets cost.
    variants["ppo2_segment_resets"] = functools.partial(ours, base.replace(algo="ppo2", reset_states="per_segment"))
    # Minibatches gathered by index in each step instead of a permuted copy of the batch per epoch.
    variants["ppo2_index_gather"] = functools.partial(ours, base.replace(algo="ppo2", minibatch_gather="index"))
    # The networks' layers in bfloat16 (mixed precision).
    variants["ppo2_bfloat16"] = functools.partial(ours, base.replace(algo="ppo2", network_dtype="bfloat16"))
    for d in args.depths:
        variants[f"ppn_d{d}"] = functools.partial(ours, base.replace(algo="ppn", depth=d))
    for d in args.scanned_depths:
        variants[f"ppn_d{d}_scanned"] = functools.partial(ours, base.replace(algo="ppn", depth=d, unroll_depth=False))
    for d in args.gathered_depths:
        variants[f"ppn_d{d}_index_gather"] = functools.partial(
            ours, base.replace(algo="ppn", depth=d, minibatch_gather="index"))
    for d in args.bfloat16_depths:
        variants[f"ppn_d{d}_bfloat16"] = functools.partial(
            ours, base.replace(algo="ppn", depth=d, network_dtype="bfloat16"))
    for name in args.without:
        del variants[name]
    start = time.time()
    with concurrent.futures.ThreadPoolExecutor(len(variants)) as pool:
        compiled = dict(zip(variants, pool.map(compile_variant, variants.values()), strict=True))
    result["compile_wall_s"] = time.time() - start
    samples = {"raw_env": num_envs * seeds * raw_steps}
    sps = {}
    for name, (fn, arg, compile_s) in compiled.items():
        result["compile_s"][name] = compile_s
        steps = samples.get(name, args.iterations * num_envs * args.unroll_length * seeds)
        sps[name] = steps / steady_seconds(fn, arg, args.calls)
        print(f"{name}: {sps[name]:.0f} env steps/s, compiled in {compile_s:.1f} s", file=sys.stderr, flush=True)
    result["raw_env_sps"] = sps["raw_env"]
    result["ppo2_sps"] = sps["ppo2"]
    result["ppo2_1_epoch_sps"] = sps.get("ppo2_1_epoch")
    result["ppo2_segment_resets_sps"] = sps.get("ppo2_segment_resets")
    result["ppo2_index_gather_sps"] = sps.get("ppo2_index_gather")
    result["ppo2_bfloat16_sps"] = sps.get("ppo2_bfloat16")
    result["ppn_sps"] = {str(d): sps[f"ppn_d{d}"] for d in args.depths}
    result["ppn_unroll_depth"] = base.unroll_depth  # what ppn_sps ran with
    result["ppn_scanned_sps"] = {str(d): sps[f"ppn_d{d}_scanned"] for d in args.scanned_depths}
    result["ppn_index_gather_sps"] = {str(d): sps[f"ppn_d{d}_index_gather"] for d in args.gathered_depths}
    result["ppn_bfloat16_sps"] = {str(d): sps[f"ppn_d{d}_bfloat16"] for d in args.bfloat16_depths}
    result["brax_ppo_sps"] = None
    result["peak_gpu_mem_bytes"] = peak_memory()
    os.makedirs(args.out, exist_ok=True)
    devices = "" if args.num_devices == 1 else f"-{parallel.plan(base, seeds).num_devices}dev"
    tag = f"-{args.tag}" if args.tag else ""
    path = os.path.join(args.out, f"{result['card']}-{args.task}-{args.setting}{devices}{tag}.json")

    def write() -> None:  # after our variants, and again after brax's PPO: a run cut short keeps what it measured
        with open(path, "w") as f:
            json.dump(result, f, indent=2)

    write()
    if not args.no_brax:
        total_s, result["brax_ppo_sps"] = brax_ppo(args.task, num_envs, args.unroll_length, args.num_minibatches,
                                                   args.epochs, args.iterations)
        result["compile_s"]["brax_ppo_total_run"] = total_s
    result["peak_gpu_mem_bytes"] = peak_memory()
    write()

    raw = result["raw_env_sps"]
    brax = result["brax_ppo_sps"]
    rows = [(label, sps[name], result["compile_s"][name]) for label, name in (
        ("raw simulator", "raw_env"), ("ppo2", "ppo2"), ("ppo2, 1 epoch", "ppo2_1_epoch"),
        ("ppo2, seg. resets", "ppo2_segment_resets"), ("ppo2, by index", "ppo2_index_gather"),
        ("ppo2, bfloat16", "ppo2_bfloat16")) if name in sps]
    rows += [(f"ppn d={d}", sps, result["compile_s"][f"ppn_d{d}"]) for d, sps in result["ppn_sps"].items()]
    rows += [(f"ppn d={d} scanned", sps, result["compile_s"][f"ppn_d{d}_scanned"])
             for d, sps in result["ppn_scanned_sps"].items()]
    rows += [(f"ppn d={d} by index", sps, result["compile_s"][f"ppn_d{d}_index_gather"])
             for d, sps in result["ppn_index_gather_sps"].items()]
    rows += [(f"ppn d={d} bfloat16", sps, result["compile_s"][f"ppn_d{d}_bfloat16"])
             for d, sps in result["ppn_bfloat16_sps"].items()]
    print(f"\n{result['device_kind']}, jax {jax.__version__}, {args.task}, {args.setting}: {num_envs} envs x "
          f"{args.unroll_length} steps, {seeds} seeds; wrote {path}")
    print(f"{'variant':<18} {'SPS':>12} {'/ raw':>7} {'/ ppo2':>7} {'/ brax':>7} {'compile s':>10}")
    for name, sps, comp in rows:
        vs_brax = f"{sps / brax:7.2f}" if brax else "    n/a"
        print(f"{name:<18} {sps:12.0f} {sps / raw:7.2f} {sps / result['ppo2_sps']:7.2f} {vs_brax} {comp:10.1f}")
    if brax:
        print(f"{'brax ppo (1 seed)':<18} {brax:12.0f} {brax / raw:7.2f} {brax / result['ppo2_sps']:7.2f} "
              f"{1.0:7.2f} {'':>10}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
