"""The training command: `python train.py [--config FILE] [--FIELD VALUE ...]`.

Every config field is an option (its help text is the field's docstring). A bad value ends the program with one
sentence on stderr and exit code 2, before anything is compiled.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from ppn_jax.config import FIELDS, Config, ConfigError, coerce, field_help, field_kind, load_yaml, validate


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="train.py",
        description="Train PPN or PPO2 on an MJX task. Defaults: PPN (d=2) on inverted_pendulum, 1M steps.",
        argument_default=argparse.SUPPRESS,
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--config", metavar="FILE", help="YAML file of field: value; options below override it.")
    defaults = Config()
    for name in FIELDS:
        parser.add_argument(
            f"--{name}",
            metavar="VALUE",
            help=f"{field_help(name)} [{field_kind(name)}; default {getattr(defaults, name)!r}]",
        )
    return parser


def config_from_args(argv: list[str] | None = None) -> Config:
    args = vars(build_parser().parse_args(argv))
    config_file = args.pop("config", None)
    config = load_yaml(config_file) if config_file else Config()
    config = config.replace(**{name: coerce(name, value) for name, value in args.items()})
    return validate(config)


def main(argv: list[str] | None = None) -> int:
    try:
        config = config_from_args(argv)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    summary = train_run(config)
    print(json.dumps({k: summary[k] for k in ("run_dir", "mean_return", "std_return", "wall_s")}))
    return 0


def train_run(config: Config) -> dict:
    """Train `config.seeds` agents (vmapped) chunk by chunk, logging to a new run directory; returns the summary."""
    import jax
    import numpy as np

    from ppn_jax import runlog
    from ppn_jax.trainer import make_train

    start = time.time()
    run_dir = runlog.make_run_dir(config)
    print(f"run directory {run_dir}; devices {jax.devices()}", file=sys.stderr)
    trainer = make_train(config)
    keys = jax.vmap(jax.random.PRNGKey)(np.arange(config.seed, config.seed + config.seeds))
    state = jax.jit(jax.vmap(trainer.init))(keys)
    chunk = jax.jit(jax.vmap(trainer.train_chunk), donate_argnums=0).lower(state).compile()
    compile_s = time.time() - start
    print(f"compiled in {compile_s:.1f}s; {config.num_iterations} iterations of {config.batch_size} steps "
          f"x {config.seeds} seeds", file=sys.stderr)

    writer = runlog.MetricsWriter(run_dir, config.tensorboard)
    progress = runlog.Progress(config.num_iterations * config.batch_size, config.progress)
    train_start = time.time()
    rows: list[dict] = []
    try:
        for c in range(config.num_chunks):
            state, metrics = chunk(state)
            chunk_rows = runlog.metric_rows(jax.device_get(metrics), c * config.iterations_per_chunk, config.seed)
            elapsed = time.time() - train_start
            steps = chunk_rows[-1]["env_steps"]
            for row in chunk_rows:
                row["wall_s"] = round(elapsed, 3)
            writer.write(chunk_rows)
            rows.extend(chunk_rows)
            recent = [v for v in runlog.final_returns(rows, last=3).values()]
            progress.update(steps, steps * config.seeds / elapsed, np.mean(recent) if recent else None, elapsed)
    finally:
        progress.close()
        writer.close()

    if config.eval_episodes:
        summary_eval = evaluate_final(trainer, state)
    returns = runlog.final_returns(rows)
    values = [v for v in returns.values()]
    wall = time.time() - start
    summary = {
        "run_dir": run_dir,
        "task": config.task,
        "algo": config.algo,
        "seeds": config.seeds,
        "env_steps": config.num_iterations * config.batch_size,
        "final_return_by_seed": {str(k): v for k, v in returns.items()},
        "mean_return": float(np.mean(values)) if values else None,
        "std_return": float(np.std(values)) if values else None,
        "compile_s": round(compile_s, 2),
        "train_s": round(time.time() - train_start, 2),
        "wall_s": round(wall, 2),
        "sps": round(config.num_iterations * config.batch_size * config.seeds / (time.time() - train_start), 1),
        "device": str(jax.devices()[0]),
    }
    if config.eval_episodes:
        summary.update(summary_eval)
    with open(os.path.join(run_dir, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)
    return summary


def evaluate_final(trainer, state) -> dict:
    """Deterministic mpc episodes of every seed's final policy (vmapped over seeds)."""
    import jax
    import numpy as np

    from ppn_jax.evaluate import run_episodes
    from ppn_jax.trainer import current_log_std

    config = trainer.config

    def one_seed(state, key):
        return run_episodes(
            trainer.env, trainer.network, state.params["net"],
            state.obs_stats if config.normalize_observations else None, current_log_std(config, state)[1], key,
            num_episodes=config.eval_episodes, episode_length=config.episode_length, deterministic=True,
            obs_clip=state.hparams.obs_clip,
        )

    keys = jax.vmap(jax.random.PRNGKey)(np.arange(config.seeds) + 10_000 + config.seed)
    results = jax.device_get(jax.jit(jax.vmap(one_seed))(state, keys))
    per_seed = results.returns.mean(axis=1)
    return {
        "eval_return_by_seed": {str(config.seed + k): float(v) for k, v in enumerate(per_seed)},
        "eval_mean_return": float(per_seed.mean()),
        "eval_std_return": float(per_seed.std()),
    }
