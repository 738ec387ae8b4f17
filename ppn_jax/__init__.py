"""ppn_jax: Policy Prediction Networks (Wellmer & Kwok 2019) and PPO2 on MJX, in JAX.

The public API is imported lazily, so that the command can check its arguments before JAX and MJX load.
"""

import importlib
import os

# jaxlib 0.10's CPU LAPACK kernels (the Cholesky of MJX's constraint solver) split a large batch of matrices over
# XLA's intra-op thread pool and wait for it from a thread of that pool. XLA's concurrency-optimised scheduler can
# start as many such calls at once as the pool has threads, and then every thread waits forever (a deadlock that
# tests/test_cpu_scheduler.py reproduces). The flag only changes CPU compilation, and only takes effect if set
# before JAX starts its CPU backend.
CPU_SCHEDULER_FLAG = "--xla_cpu_enable_concurrency_optimized_scheduler"
if CPU_SCHEDULER_FLAG not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {CPU_SCHEDULER_FLAG}=false".strip()

# MuJoCo picks its GL backend when first imported; headless machines (servers, Colab) need EGL, a GPU's or Mesa's.
os.environ.setdefault("MUJOCO_GL", "egl")

_API = {
    "Config": "ppn_jax.config",
    "ConfigError": "ppn_jax.config",
    "HyperParams": "ppn_jax.program",
    "hyperparams": "ppn_jax.program",
    "load_yaml": "ppn_jax.config",
    "validate": "ppn_jax.config",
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
}

__all__ = sorted(_API)


def __getattr__(name):
    if name in _API:
        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'ppn_jax' has no attribute {name!r}")
