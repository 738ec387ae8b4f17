"""Trained agents out of a run directory: `load_policy` for deployment, `load_agents` for evaluation.

Both read a checkpoint's own record of its run (config, task, seeds, sizes; config.yaml must agree with it), its
parameters and observation statistics; neither builds the trainer, compiles the training step or touches the env.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ppn_jax import checkpoint, distribution, normalize
from ppn_jax.config import Config, ConfigError, from_dict
from ppn_jax.networks import Network, act, make_network
from ppn_jax.process import prepare_process
from ppn_jax.rundir import saved_config
from ppn_jax.validation import validate


class Agents(NamedTuple):
    """Every seed of a checkpoint; array leaves have a leading seed axis [N, ...]."""

    config: Config
    network: Network
    params: Any  # network parameters
    obs_stats: normalize.RunningStats | None  # None when the run did not normalise observations
    log_std: jax.Array  # [N, A] the log-std the policy acted with at the checkpoint
    obs_clip: jax.Array  # [N]
    iteration: int
    seeds: list[int]


def checkpoint_config(run_dir: str, iteration: int, meta: dict) -> Config:
    """The config a checkpoint was saved with (its own record, not config.yaml, which a later command may have
    rewritten); CheckpointError where config.yaml disagrees with it on the task or the number of seeds."""
    config = validate(from_dict(meta["config"]), own_env=True)  # a run of an env object of its own loads too
    on_disk = saved_config(run_dir)
    for name in ("task", "seeds", "seed", "network", "hidden_size", "project_states"):
        if getattr(on_disk, name) != getattr(config, name):
            raise checkpoint.CheckpointError(
                f"{run_dir}'s config.yaml says {name}={getattr(on_disk, name)!r}, but checkpoint {iteration} was saved "
                f"with {name}={getattr(config, name)!r}; the run directory holds parts of two runs.")
    return config


def load_agents(run_dir: str, iteration: int | None = None, network: Network | None = None) -> Agents:
    """Load a run's checkpoint (default: the newest), as its own record describes it (seeds, task, sizes).
    Raises ConfigError / CheckpointError with one sentence. The newest checkpoint of a run still training may be
    rotated away while it is read: then the newest one after it is read instead. network: the `Network` of your
    own that the run trained (`make_train(config, network=...)`); default: the one its config names."""
    prepare_process()
    saved_config(run_dir)  # a clear sentence for a folder that is no run directory
    if iteration is not None:
        return _load_agents(run_dir, iteration, network)
    for _ in range(4):
        newest = checkpoint.latest_iteration(run_dir)
        try:
            return _load_agents(run_dir, newest, network)
        except checkpoint.CheckpointError:
            if newest in checkpoint.saved_iterations(run_dir):
                raise  # still there: damaged, not replaced
    return _load_agents(run_dir, checkpoint.latest_iteration(run_dir), network)


def _load_agents(run_dir: str, iteration: int, network: Network | None) -> Agents:
    if iteration not in checkpoint.saved_iterations(run_dir):
        raise checkpoint.CheckpointError(f"{run_dir} has no checkpoint {iteration}; it has "
                                         f"{checkpoint.saved_iterations(run_dir)}.")
    meta = checkpoint.read_meta(run_dir, iteration)
    config = checkpoint_config(run_dir, iteration, meta)
    raw = checkpoint.nest(checkpoint.restore_flat(run_dir, iteration))
    held = int(raw["iteration"].shape[0])
    if held != config.seeds:
        raise checkpoint.CheckpointError(f"checkpoint {iteration} in {run_dir} holds {held} agents, but its record "
                                         f"says seeds={config.seeds}.")
    hp = raw["hparams"]
    if config.std_mode == "learned":  # (a program mixing std modes gave scheduled agents an unused log-std too)
        log_std = jnp.asarray(raw["params"]["log_std"])
    else:
        scheduled = distribution.scheduled_log_std(raw["env_steps"], config.total_steps, hp["sigma_start"],
                                                   hp["sigma_end"], np)
        log_std = np.broadcast_to(scheduled[:, None], (config.seeds, meta["action_size"]))
    stats = raw["obs_stats"]
    return Agents(
        config=config,
        network=network or make_network(config.network, meta["action_size"], config.hidden_size,
                                        config.project_states, config.network_dtype),
        params=jax.tree.map(jnp.asarray, raw["params"]["net"]),
        obs_stats=normalize.RunningStats(*(jnp.asarray(stats[k]) for k in ("mean", "var", "count")))
        if config.normalize_observations else None,
        log_std=log_std,
        obs_clip=jnp.asarray(hp["obs_clip"]),
        iteration=iteration,
        seeds=list(range(config.seed, config.seed + config.seeds)),
    )


def _select(tree, index: int):
    return jax.tree.map(lambda x: x[index], tree)


def load_policy(run_dir: str, seed: int | None = None, iteration: int | None = None,
                network: Network | None = None) -> Callable:
    """A jit-able policy of one seed: `act(obs [..., O], key=None) -> action [..., A]` in the env's bounds.

    The observation normaliser is folded in. Without a key the action is the policy mean (deterministic); with a
    key it is sampled with the std the policy had at the checkpoint. `seed` is the agent's seed as in the metrics
    (default: the run's first). network: as for `load_agents`.
    """
    agents = load_agents(run_dir, iteration, network)
    seed = agents.seeds[0] if seed is None else seed
    if seed not in agents.seeds:
        raise ConfigError(f"seed {seed} is not in {os.path.abspath(run_dir)}; it has seeds {agents.seeds}.")
    k = agents.seeds.index(seed)
    net, params, log_std = agents.network, _select(agents.params, k), agents.log_std[k]
    stats = None if agents.obs_stats is None else _select(agents.obs_stats, k)
    obs_clip = agents.obs_clip[k]

    def policy(obs, key=None):
        mean = act(net, params, stats, obs, obs_clip)
        action = mean if key is None else distribution.sample(key, mean, log_std)
        return jnp.clip(action, -1.0, 1.0)

    return policy
