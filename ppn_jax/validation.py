"""Whether a config is one a run can train: every field's choices and range (its metadata in `config`), and the
rules between fields. `validate` runs before anything is compiled and raises `ConfigError` with one sentence
naming the field, the value and what is accepted; the command turns that into exit code 2.
"""

from __future__ import annotations

import importlib.util
import math

from ppn_jax import tasks
from ppn_jax.config import FIELDS, Config, resolve
from ppn_jax.errors import ConfigError, closest

MAX_STEPS = 2**31 - 1  # env steps per agent: the training state counts them in int32

# A field's `range` in its metadata: the values it accepts (None, where a field may be None, always passes).
RANGES = {"positive": (lambda v: v > 0, "greater than 0"), "non_negative": (lambda v: v >= 0, "0 or more"),
          "unit": (lambda v: 0.0 <= v <= 1.0, "in [0, 1]")}


def accepted_range(name: str) -> str | None:
    """The words for a field's accepted range ("greater than 0", ...), or None where its metadata sets none."""
    rule = FIELDS[name].metadata.get("range")
    return RANGES[rule][1] if rule else None


# Fields that act only on depths >= 1 or on the reward head, which PPO2 does not have.
PPN_ONLY_FIELDS = ("depth_weighting", "encoder_model_gradients", "reward_target")


def _check(ok: bool, message: str) -> None:
    if not ok:
        raise ConfigError(message)


def _choice(config: Config, name: str, choices: tuple[str, ...]) -> None:
    value = getattr(config, name)
    _check(value in choices, f"{name}={value!r} is not accepted{closest(str(value), choices)}; expected one of "
           f"{', '.join(choices)}.")


def validate(config: Config, own_env: bool = False) -> Config:
    """Check every field; return the config `resolve`d or raise ConfigError with one sentence. own_env: the run
    trains an environment object of its own, and `task` is only its label."""
    tasks.check_name(config.task, own_env)
    for name, f in FIELDS.items():
        if "choices" in f.metadata:
            _choice(config, name, f.metadata["choices"])
    for name, f in FIELDS.items():
        value = getattr(config, name)
        _check(not isinstance(value, float) or math.isfinite(value),
               f"{name}={value} is not accepted; it must be a finite number.")
        if "range" in f.metadata and value is not None:
            ok, words = RANGES[f.metadata["range"]]
            _check(ok(value), f"{name}={value} is not accepted; it must be {words}.")
    _check(config.clip_eps < 1.0, f"clip_eps={config.clip_eps} is not accepted; it must lie in (0, 1), since the "
           "ratio is clipped to [1 - clip_eps, 1 + clip_eps].")
    _check(config.num_iterations * config.batch_size <= MAX_STEPS,
           f"total_steps={config.total_steps} is not accepted; a run takes at most {MAX_STEPS:,} env steps per agent "
           "(its step counters are 32-bit), after rounding up to whole chunks.")
    if config.wandb is not None:
        _check(bool(config.wandb.strip()), "wandb='' is not accepted; give a Weights & Biases project name.")
        _check(importlib.util.find_spec("wandb") is not None,
               f"wandb={config.wandb!r} needs Weights & Biases: pip install 'ppn_jax[wandb]'.")
    if config.run_name is not None:
        _check(bool(config.run_name.strip()) and config.run_name == config.run_name.strip()
               and config.run_name not in (".", "..") and "/" not in config.run_name
               and "\\" not in config.run_name and "\0" not in config.run_name,
               f"run_name={config.run_name!r} is not accepted; it must be a plain directory name, without '/' or "
               "spaces at its ends.")
    _check(
        config.batch_size % config.num_minibatches == 0,
        f"num_minibatches={config.num_minibatches} is not accepted; it must divide num_envs * unroll_length = "
        f"{config.batch_size}.",
    )
    _check(
        config.checkpoint_every % config.iterations_per_chunk == 0,
        f"checkpoint_every={config.checkpoint_every} is not accepted; it must be a multiple of "
        f"iterations_per_chunk={config.iterations_per_chunk} (or 0).",
    )
    _check(config.eval_every % config.iterations_per_chunk == 0,
           f"eval_every={config.eval_every} is not accepted; it must be a multiple of "
           f"iterations_per_chunk={config.iterations_per_chunk} (or 0).")
    _check(not config.eval_every or config.eval_episodes > 0,
           f"eval_every={config.eval_every} is not accepted with eval_episodes=0; give eval_episodes >= 1.")
    if config.algo == "ppo2":
        for name in ("depth", "d_pi", "d_v", "d_r", "alpha_r"):
            _check(
                getattr(config, name) is None,
                f"{name}={getattr(config, name)} is not accepted with algo=ppo2; PPO2 is PPN with alpha_r=0, "
                "d_pi=1, d_v=0, d_r=0: use algo=ppn to set it.",
            )
        for name in PPN_ONLY_FIELDS:
            _check(
                getattr(config, name) == FIELDS[name].default,
                f"{name}={getattr(config, name)!r} is not accepted with algo=ppo2; it changes only PPN's terms at "
                "depths >= 1 and its reward head: use algo=ppn to set it.",
            )
    else:
        _check(
            config.network == "ppn",
            f"network={config.network!r} is not accepted with algo=ppn; PPN needs the 'ppn' network.",
        )
        _check(
            config.depth is None or config.depth >= 1,
            f"depth={config.depth} is not accepted; it must be at least 1.",
        )
        d_pi, d_v, d_r = config.depths
        _check(d_pi >= 1, f"d_pi={d_pi} is not accepted; it must be at least 1.")
        _check(d_v >= 0, f"d_v={d_v} is not accepted; it must be 0 or more.")
        _check(d_r >= 0, f"d_r={d_r} is not accepted; it must be 0 or more.")
        _check(
            config.num_states <= config.unroll_length,
            f"depth (d_pi={d_pi}, d_v={d_v}, d_r={d_r}) is not accepted with unroll_length={config.unroll_length}; "
            "the depth rollout needs max(d_pi, d_v + 1, d_r) <= unroll_length.",
        )
    return resolve(config)
