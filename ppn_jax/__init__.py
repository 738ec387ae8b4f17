"""ppn_jax: Policy Prediction Networks (Wellmer & Kwok 2019) and PPO2 on MJX, in JAX."""

from ppn_jax.config import Config, ConfigError, HyperParams, hyperparams, load_yaml, validate
from ppn_jax.trainer import IterationMetrics, Trainer, TrainState, make_train

__all__ = [
    "Config", "ConfigError", "HyperParams", "IterationMetrics", "TrainState", "Trainer", "hyperparams",
    "load_yaml", "make_train", "validate",
]
