"""Which runs share one compiled program, and what each agent of it carries as traced values.

Runs that agree on every static field (`program_key`) can train side by side, vmapped on one agent axis: each
agent carries its run's traced fields and its variant's readings (depths, clipping switches) as `HyperParams`, and
the update is sized for the largest depth among them (`ProgramShape`).
"""

from __future__ import annotations

import typing
from typing import Any

import jax
import numpy as np

from ppn_jax.config import FIELDS, Config, ConfigError, field_kind

# The traced fields, each carried as a float32 scalar under its own name; the schema's kinds decide which they are.
TRACED_FIELDS = tuple(name for name in FIELDS if field_kind(name) == "traced")

# What a traced field left as None stands for.
TRACED_DEFAULTS = {
    "value_clip_eps": lambda c: c.clip_eps if c.value_clip_eps is None else c.value_clip_eps,
    "reward_clip_eps": lambda c: c.clip_eps if c.reward_clip_eps is None else c.reward_clip_eps,
    "alpha_r": lambda c: c.reward_coef,  # PPO2's is 0, PPN's defaults to PPN_DEFAULT_ALPHA_R
}

# The variant fields as the loss and the update read them, each with its dtype.
VARIANT_READINGS = {
    "d_pi": (np.int32, lambda c: c.depths[0]),  # policy terms at depths i < d_pi
    "d_v": (np.int32, lambda c: c.depths[1]),  # value terms at depths i <= d_v
    "d_r": (np.int32, lambda c: c.depths[2]),  # reward terms at depths i < d_r
    "clip_heads": (np.bool_, lambda c: c.clipping != "none"),  # value and reward heads clipped
    "ungrounded": (np.bool_, lambda c: c.clipping == "ungrounded"),  # clip around the old parameters' rollout
    "real_state_full": (np.bool_, lambda c: c.depth_weighting == "real_state_full"),
    "encoder_model_gradients": (np.bool_, lambda c: c.encoder_model_gradients),  # depth >= 1 terms train it
    "standardize_reward_target": (np.bool_, lambda c: c.reward_target == "standardized"),
    "learned_std": (np.bool_, lambda c: c.std_mode == "learned"),  # else the schedule
    "huber": (np.bool_, lambda c: c.regression_loss == "huber"),  # else squared
    "bootstrap_truncation": (np.bool_, lambda c: c.bootstrap_truncation),  # else a time-limit cut ends the return
    "minibatch_advantages": (np.bool_, lambda c: c.advantage_scope == "minibatch"),  # else 'batch'
    "orthogonal_init": (np.bool_, lambda c: c.network_init == "orthogonal"),  # else 'lecun'
}

# Config properties the program reads as numbers: the run's iterations (total_steps rounded up to whole chunks),
# for the learning rate's annealing.
DERIVED = {"num_iterations": lambda c: c.num_iterations}

# Carried in the training state, so a vmapped run may vary them per agent without recompiling.
HyperParams = typing.NamedTuple("HyperParams", [(name, Any) for name in (*TRACED_FIELDS, *VARIANT_READINGS, *DERIVED)])
HyperParams.__doc__ = """The traced fields (TRACED_FIELDS), the variant fields' readings (VARIANT_READINGS) and the
derived numbers (DERIVED) of one agent as scalars."""


def hyperparams(config: Config) -> HyperParams:
    """The config's traced fields, variant readings and derived numbers as float32, int32 and bool scalars (numpy:
    made on the host, they become a program's arguments without compiling anything). The numbers are float32: the
    schedules divide by total_steps and num_iterations in float32."""
    values = {name: np.float32(TRACED_DEFAULTS[name](config) if name in TRACED_DEFAULTS else getattr(config, name))
              for name in TRACED_FIELDS}
    values.update({name: dtype(read(config)) for name, (dtype, read) in VARIANT_READINGS.items()})
    values.update({name: np.float32(read(config)) for name, read in DERIVED.items()})
    return HyperParams(**values)


def agent_seeds(first: int, count: int) -> np.ndarray:
    """[count] uint32 seeds first, first + 1, ...: a program turns seed s into `jax.random.PRNGKey(s)` itself (the
    same key as from the Python int, which PRNGKey also reads modulo 2**32), so the host compiles nothing for it."""
    return (np.arange(first, first + count, dtype=np.int64) % 2**32).astype(np.uint32)


class ProgramShape(typing.NamedTuple):
    """The compile-time sizes of the update, shared by every agent of one program."""

    num_states: int  # abstract states s^0..s^{S-1} rolled out: the largest num_states of the agents
    use_reward: bool  # some agent trains the reward head (d_r > 0)
    ungrounded: bool  # some agent needs the ungrounded references
    real_state_full: bool  # some agent weighs the real state's terms in full
    stop_encoder_gradients: bool  # some agent keeps depth >= 1 terms from training the encoder
    # The values the program's agents take of each choice below: one value compiles that choice's code alone, two
    # compile both and select per agent.
    std_modes: tuple[str, ...] = ("schedule",)
    regression_losses: tuple[str, ...] = ("huber",)
    bootstrap_truncation: tuple[bool, ...] = (True,)
    advantage_scopes: tuple[str, ...] = ("batch",)
    network_inits: tuple[str, ...] = ("lecun",)


def program_shape(configs: typing.Sequence[Config]) -> ProgramShape:
    def values(name):
        return tuple(sorted({getattr(c, name) for c in configs}))

    return ProgramShape(
        num_states=max(c.num_states for c in configs),
        use_reward=any(c.depths[2] > 0 for c in configs),
        ungrounded=any(c.clipping == "ungrounded" for c in configs),
        real_state_full=any(c.depth_weighting == "real_state_full" for c in configs),
        stop_encoder_gradients=any(not c.encoder_model_gradients for c in configs),
        std_modes=values("std_mode"),
        regression_losses=values("regression_loss"),
        bootstrap_truncation=values("bootstrap_truncation"),
        advantage_scopes=values("advantage_scope"),
        network_inits=values("network_init"),
    )


# Traced and host fields that the shared chunk loop of one program reads, so its runs must agree on them.
LOOP_FIELDS = ("total_steps", "checkpoint_every", "eval_every")


def program_key(config: Config) -> tuple:
    """Runs with equal keys can train in one compiled program: they agree on every static field and on the
    chunk loop's fields."""
    return tuple((name, getattr(config, name)) for name in FIELDS
                 if field_kind(name) == "static" or name in LOOP_FIELDS)


def check_shareable(configs: typing.Sequence[Config]) -> None:
    """ConfigError naming the first field that keeps these runs from sharing one program."""
    first = program_key(configs[0])
    for config in configs[1:]:
        for (name, want), (_, value) in zip(first, program_key(config), strict=True):
            if value != want:
                raise ConfigError(f"{name}={value!r} differs from {want!r}: runs in one program may differ only "
                                  f"in traced, variant and host fields, and agree on {' and '.join(LOOP_FIELDS)}.")


def init_program(trainer):
    """The trainer's init over agents, from their seeds ([N] uint32, `agent_seeds`) and hyperparameters."""
    def init(seed, hp):
        return trainer.init(jax.random.PRNGKey(seed), hp)

    return jax.vmap(init)


def init_args(configs: list[Config]):
    """The init program's arguments for the agents of `configs`, in order: numpy arrays made on the host."""
    seeds = np.concatenate([agent_seeds(c.seed, c.seeds) for c in configs])
    per_run = [jax.tree.map(lambda x, n=c.seeds: np.broadcast_to(x, (n,) + x.shape), hyperparams(c)) for c in configs]
    return seeds, jax.tree.map(lambda *xs: np.concatenate(xs), *per_run)
