"""ppn_jax: Policy Prediction Networks (Wellmer & Kwok 2019) and PPO2 on MJX, in JAX.

The public API is imported lazily, so that the command can check its arguments before JAX and MJX load.
"""

import importlib

_API = {
    "Config": "ppn_jax.config",
    "ConfigError": "ppn_jax.config",
    "HyperParams": "ppn_jax.program",
    "hyperparams": "ppn_jax.program",
    "load_yaml": "ppn_jax.config",
    "validate": "ppn_jax.validation",
    "IterationMetrics": "ppn_jax.trainer",
    "TrainState": "ppn_jax.trainer",
    "Trainer": "ppn_jax.trainer",
    "make_train": "ppn_jax.trainer",
    "train_run": "ppn_jax.runner",
    "load_policy": "ppn_jax.policy",
    "load_agents": "ppn_jax.policy",
    "run_episodes": "ppn_jax.evaluate",
    "evaluate_agents": "ppn_jax.evaluate",
    "train_runs": "ppn_jax.runner",
    "ChunkEnd": "ppn_jax.runner",
    "RunInterrupted": "ppn_jax.errors",
    "Network": "ppn_jax.networks",
    "PPNModel": "ppn_jax.networks",
    "network_from_module": "ppn_jax.networks",
    "prepare_process": "ppn_jax.process",
}

__all__ = sorted(_API)


def __getattr__(name):
    if name in _API:
        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'ppn_jax' has no attribute {name!r}")
