"""The one configuration type: its fields with their kinds, help and accepted values; configs read from YAML and
overrides, and written back.

Every field carries its help text and its kind:

- ``static``: a compile-time constant (a shape, a count, a choice of code path). Changing it recompiles.
- ``traced``: a number that enters the compiled program as an array (`program.HyperParams`), so it can differ
  per vmapped agent without recompiling.
- ``variant``: the algorithm's choices (algorithm, depths, clipping scheme). Each agent carries them as traced
  values, so runs that differ only in variant and traced fields train side by side in one compiled program, sized
  for the largest depth among them (`program.ProgramShape`); a lone run's program is sized for itself.
- ``host``: used only by the command on the host (paths, display).

Each field's metadata also holds its accepted values (`choices`, a `range` of `validation.RANGES`);
`validation.validate` checks them and the rules between fields before anything is compiled.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field
from typing import Any

import yaml

from ppn_jax import tasks
from ppn_jax.errors import ConfigError, closest
from ppn_jax.files import read_yaml, write_atomically

ALGOS = ("ppn", "ppo2")
NETWORKS = ("ppn", "baselines")
STD_MODES = ("schedule", "learned")
CLIPPING_SCHEMES = ("grounded", "ungrounded", "none")
REGRESSION_LOSSES = ("huber", "squared")
PARALLEL_MODES = ("auto", "seeds", "envs", "none")
RESET_STATES = ("every_step", "per_segment")
MINIBATCH_GATHERS = ("copy", "index")
NETWORK_DTYPES = ("float32", "bfloat16")
DEPTH_WEIGHTINGS = ("mean", "real_state_full")
REWARD_TARGETS = ("scaled", "standardized")
NETWORK_INITS = ("lecun", "orthogonal")
ADVANTAGE_SCOPES = ("batch", "minibatch")


# Named starting points that a sweep spec (`preset:`) builds its runs on: each sets fields away from the defaults,
# and runs built on one are named and labelled by what they change from it.
PRESETS = {
    # PPO2 as OpenAI baselines' ppo2 configures it for MuJoCo (its `mujoco` defaults, VecNormalize and ortho_init),
    # in its one-env, 2048-step layout; the fields it shares with our defaults are not repeated.
    "baselines": dict(
        algo="ppo2", network="baselines", network_init="orthogonal", std_mode="learned", init_log_std=0.0,
        regression_loss="squared", advantage_scope="minibatch", bootstrap_truncation=False, num_envs=1,
        unroll_length=2048,
    ),
}

# Defaults that depend on the algorithm: a PPN field left as None takes its value from here.
PPN_DEFAULT_DEPTH = 2
PPN_DEFAULT_ALPHA_R = 1.0  # not given by the paper; TreeQN's value


def _field(default, kind: str, help: str, **kwargs):
    return field(default=default, metadata={"kind": kind, "help": help, **kwargs})


@dataclass(frozen=True)
class Config:
    """Everything a run needs. Defaults are the paper's (OpenAI baselines PPO2 on MuJoCo) unless noted; the run's
    length is short by default, so that a first run ends when it has learned."""

    # --- task and algorithm -------------------------------------------------------------------------------
    task: str = _field("inverted_pendulum", "static", "Environment: one of "
                       f"{', '.join(tasks.BUILTIN_TASKS + tasks.GYM_TASKS)} (a gym/ task also as NAME:"
                       f"{'|'.join(tasks.GYM_VARIANTS)}), or playground/NAME (MuJoCo Playground); --list_tasks lists "
                       "them all.", metavar="NAME")
    algo: str = _field(
        "ppn", "variant", "Algorithm: 'ppn' or 'ppo2' (PPN with alpha_r=0, d_pi=1, d_v=0).", choices=ALGOS
    )
    network: str = _field(
        "ppn",
        "static",
        "Network: 'ppn' (encoder + transition + heads, 128 tanh; PPO2 uses its encoder and heads) or "
        "'baselines' (separate 64x64 tanh actor and critic, PPO2 only).", choices=NETWORKS
    )
    network_init: str = _field(
        "lecun", "variant", "Initial weights: 'lecun' (LeCun normal; the policy head's scaled by 0.01) or "
        "'orthogonal' (OpenAI baselines': orthogonal with gain sqrt(2) for hidden and transition layers, 0.01 for the "
        "policy head, 1 for the value and reward heads). Biases start at zero either way.", choices=NETWORK_INITS
    )
    hidden_size: int = _field(128, "static", "Width of every hidden layer and of the abstract state (ppn network).",
                              range="positive")
    project_states: bool = _field(
        True, "static", "Project every abstract state to unit length (TreeQN's projection, the paper's choice); "
        "false drops it from the encoder and the transition (ppn network)."
    )
    network_dtype: str = _field(
        "float32", "static", "What the networks' layers compute in: 'float32' or 'bfloat16' (mixed precision: "
        "parameters, their gradients and every output stay float32; only each layer's matmul and activation "
        "run in bfloat16).", choices=NETWORK_DTYPES
    )
    episode_length: int = _field(1000, "static", "Time limit of an episode in env steps (a cut there is a truncation).",
                                 range="positive")
    reset_states: str = _field(
        "every_step", "static", "Where an env whose episode ended restarts: 'every_step' (a fresh random state made "
        "for that step: exact; a segment's unroll_length x num_envs fresh states are made in one batched reset "
        "before it and held in memory, one reset per env and step, dear where a reset simulates, as Playground's "
        "CheetahRun does) or 'per_segment' (one fresh state per env made when the segment starts; an env ending "
        "twice in one segment restarts from the same state).",
        choices=RESET_STATES
    )

    # --- sizes ----------------------------------------------------------------------------------------------
    num_envs: int = _field(64, "static", "Environments stepped in parallel per agent.", range="positive")
    unroll_length: int = _field(32, "static", "Steps per environment per iteration (n); a batch is num_envs * this.",
                                range="positive")
    num_minibatches: int = _field(32, "static", "Minibatches per epoch; must divide num_envs * unroll_length.",
                                  range="positive")
    num_epochs: int = _field(10, "static", "Passes over each batch (K).", range="positive")
    minibatch_gather: str = _field(
        "copy", "static", "How an epoch's shuffled minibatches are formed: 'copy' (the whole batch permuted once per "
        "epoch, then sliced) or 'index' (each minibatch step gathers its own samples by index, so no shuffled copy "
        "of the batch is made). Results are the same.", choices=MINIBATCH_GATHERS
    )
    total_steps: int = _field(
        100_000, "traced", "Env steps per agent (the default 100K trains the embedded inverted_pendulum run to its "
        "maximum return in about a minute on a 2-core CPU; the paper's runs, the ready configs and the sweeps take "
        "1M); rounded up to whole chunks of iterations_per_chunk iterations. "
        "The schedules read it as an argument, so runs of other lengths reuse the compiled program; the runs of one "
        "program agree on it.", range="positive"
    )
    iterations_per_chunk: int = _field(
        10, "static", "Iterations compiled into one call; the host logs and shows progress between chunks.",
        range="positive"
    )

    # --- devices ----------------------------------------------------------------------------------------------
    parallel: str = _field(
        "auto", "static", "How a program spreads over devices: 'auto' (the seed axis over the most devices that "
        "divide the agent count), 'seeds' (agents split across devices), 'envs' (each agent's envs split across "
        "devices, gradients averaged) or 'none' (one device). Results do not depend on it beyond float rounding.",
        choices=PARALLEL_MODES
    )
    num_devices: int = _field(0, "static", "Devices to use (0: every device jax.devices() lists).",
                              range="non_negative")

    # --- PPN depths and coefficients ---------------------------------------------------------------------
    depth: int | None = _field(None, "variant", "PPN depth d for all heads (default 2); ppo2 takes no depth.")
    d_pi: int | None = _field(None, "variant", "Policy depth (default: depth); ppo2 uses 1.")
    d_v: int | None = _field(None, "variant", "Value depth (default: depth); ppo2 uses 0.")
    d_r: int | None = _field(None, "variant", "Reward depth (default: depth); ppo2 uses 0.")
    alpha_v: float = _field(0.5, "traced", "Value-loss coefficient.", range="non_negative")
    alpha_r: float | None = _field(None, "traced", "Reward-loss coefficient (ppn default 1.0); ppo2 uses 0.",
                                   range="non_negative")
    alpha_h: float = _field(0.0, "traced", "Entropy coefficient.", range="non_negative")
    clipping: str = _field(
        "grounded", "variant", "PPN clipping scheme: 'grounded', 'ungrounded' or 'none' (heads unclipped).",
        choices=CLIPPING_SCHEMES
    )
    depth_weighting: str = _field(
        "mean", "variant", "How each head's terms over depth are weighed: 'mean' (the paper's: the average of the "
        "valid terms, so the real state's term weighs 1/(number of terms)) or 'real_state_full' (the real state's "
        "term at full weight, plus the average of the valid deeper terms).", choices=DEPTH_WEIGHTINGS
    )
    encoder_model_gradients: bool = _field(
        True, "variant", "Let the terms at depths >= 1 (predicted states) train the encoder through the transition; "
        "false stops them at the encoder's output (the transition and the heads still learn from them)."
    )
    reward_target: str = _field(
        "scaled", "variant", "What the reward head predicts: 'scaled' (the reward the learner sees, after reward "
        "normalisation) or 'standardized' (that reward standardised by its mean and std over each iteration's "
        "batch, so the reward loss does not vanish when rewards are small).", choices=REWARD_TARGETS
    )
    regression_loss: str = _field(
        "huber", "variant", "Value and reward loss h: 'huber' (delta 1) or 'squared' (d^2/2).",
        choices=REGRESSION_LOSSES
    )
    unroll_depth: bool = _field(
        True, "static", "Unroll the loss's depth rollout (a lax.scan over the transition) into straight-line code: no "
        "device loop in every minibatch step (faster on a GPU; compile time grows little with depth). Results "
        "do not change beyond float rounding."
    )

    # --- optimisation ---------------------------------------------------------------------------------------
    learning_rate: float = _field(3e-4, "traced", "Adam learning rate at the start of the run.", range="positive")
    anneal_lr: bool = _field(True, "static", "Anneal the learning rate linearly to 0 over the run.")
    max_grad_norm: float = _field(0.5, "traced", "Global gradient-norm clip.", range="positive")
    gamma: float = _field(0.99, "traced", "Discount factor.", range="unit")
    gae_lambda: float = _field(0.95, "traced", "GAE lambda.", range="unit")
    clip_eps: float = _field(0.2, "traced", "Clip range of the policy ratio (and of the heads unless set below).",
                             range="positive")
    value_clip_eps: float | None = _field(None, "traced", "Clip range of the value head (default: clip_eps).",
                                          range="positive")
    reward_clip_eps: float | None = _field(None, "traced", "Clip range of the reward head (default: clip_eps).",
                                           range="positive")
    normalize_advantages: bool = _field(True, "static", "Standardise advantages (over advantage_scope).")
    advantage_scope: str = _field(
        "batch", "variant", "What advantages are standardised over: 'batch' (each iteration's whole batch) or "
        "'minibatch' (each minibatch on its own, as OpenAI baselines and CleanRL do).", choices=ADVANTAGE_SCOPES
    )
    bootstrap_truncation: bool = _field(
        True, "variant", "Bootstrap from the value of the final observation where an episode is cut at its time limit; "
        "false treats the cut as a termination (no bootstrap), as OpenAI baselines and CleanRL do."
    )

    # --- policy standard deviation ------------------------------------------------------------------------
    std_mode: str = _field(
        "schedule",
        "variant",
        "'schedule': std decays exponentially from sigma_start to sigma_end over the run (the paper's f_Sigma); "
        "'learned': a state-independent log-std parameter.", choices=STD_MODES
    )
    sigma_start: float = _field(0.5, "traced", "Policy std at the start of the schedule (PPO's Roboschool -0.7).",
                                range="positive")
    sigma_end: float = _field(0.2, "traced", "Policy std at the end of the schedule (PPO's Roboschool -1.6).",
                              range="positive")
    init_log_std: float = _field(0.0, "traced", "Initial learned log-std (std_mode 'learned').")

    # --- normalisation ---------------------------------------------------------------------------------------
    normalize_observations: bool = _field(True, "static", "Running observation normalisation (frozen per iteration).")
    normalize_rewards: bool = _field(True, "static", "Scale rewards by the running std of the discounted return.")
    obs_clip: float = _field(10.0, "traced", "Clip of normalised observations.", range="positive")
    reward_clip: float = _field(10.0, "traced", "Clip of scaled rewards.", range="positive")

    # --- run --------------------------------------------------------------------------------------------------
    seed: int = _field(0, "host", "Seed of the first agent; agent k uses seed + k.", range="non_negative")
    seeds: int = _field(1, "host", "Independent agents trained in one compiled program (vmap over seeds).",
                        range="positive")
    run_dir: str = _field("runs", "host", "Folder under which each run gets its own directory.")
    run_name: str | None = _field(
        None, "host", "Name of the run directory under run_dir, a plain name without '/' (default: task_algo_time)."
    )
    checkpoint_every: int = _field(
        50, "host", "Save a checkpoint every this many iterations (a multiple of iterations_per_chunk; 0: only at "
        "the end); one is always saved at the end and on Ctrl-C or SIGTERM.", range="non_negative"
    )
    keep_checkpoints: int = _field(3, "host", "How many of the newest checkpoints to keep.", range="positive")
    eval_episodes: int = _field(
        10, "host", "Episodes per seed of a deterministic evaluation of the final policy (0: none), printed beside "
        "the training return and kept in summary.json.", range="non_negative"
    )
    eval_every: int = _field(
        0, "host", "Also evaluate every this many iterations (a multiple of iterations_per_chunk; 0: only at the "
        "end), eval_episodes episodes per seed, into evaluations.jsonl; the checkpoint of the best mean evaluation "
        "return is kept in the run's best/ folder, a run directory for evaluate and load_policy.", range="non_negative"
    )
    tensorboard: bool = _field(
        False, "host", "Also write TensorBoard event files: every metric's mean, std, min and max over seeds."
    )
    wandb: str | None = _field(
        None, "host", "Also log to Weights & Biases, to this project (every metric's mean, std, min and max over "
        "seeds, and the config); off by default. WANDB_MODE=offline keeps the logs in the run directory."
    )
    progress: bool = _field(True, "host", "Show a progress line after each chunk, with the time left.")
    compilation_cache: str = _field(
        "~/.cache/ppn_jax/xla", "host", "Folder of JAX's persistent compilation cache, so that a later run of the "
        "same program loads it instead of compiling again; 'none' turns it off. JAX_COMPILATION_CACHE_DIR, where set, "
        "wins."
    )

    # --- derived values ---------------------------------------------------------------------------------------
    @property
    def batch_size(self) -> int:
        return self.num_envs * self.unroll_length

    @property
    def num_iterations(self) -> int:
        per_chunk = self.iterations_per_chunk * self.batch_size
        chunks = -(-self.total_steps // per_chunk)
        return chunks * self.iterations_per_chunk

    @property
    def num_chunks(self) -> int:
        return self.num_iterations // self.iterations_per_chunk

    @property
    def depths(self) -> tuple[int, int, int]:
        """(d_pi, d_v, d_r) after the algorithm's defaults."""
        if self.algo == "ppo2":
            return 1, 0, 0
        d = PPN_DEFAULT_DEPTH if self.depth is None else self.depth
        return (
            d if self.d_pi is None else self.d_pi,
            d if self.d_v is None else self.d_v,
            d if self.d_r is None else self.d_r,
        )

    @property
    def num_states(self) -> int:
        """Abstract states s^0..s^{S-1} the depth rollout needs: policy at d_pi, value at d_v + 1, reward at d_r."""
        d_pi, d_v, d_r = self.depths
        return max(d_pi, d_v + 1, d_r)

    @property
    def reward_coef(self) -> float:
        if self.algo == "ppo2":
            return 0.0
        return PPN_DEFAULT_ALPHA_R if self.alpha_r is None else self.alpha_r

    def replace(self, **changes) -> Config:
        return dataclasses.replace(self, **changes)


FIELDS = {f.name: f for f in dataclasses.fields(Config)}


def field_kind(name: str) -> str:
    return FIELDS[name].metadata["kind"]


def field_help(name: str) -> str:
    return FIELDS[name].metadata["help"]


def base_type(name: str) -> type:
    """The scalar type of a field (int, float, bool, str), unwrapping `X | None`."""
    hint = typing.get_type_hints(Config)[name]
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    return args[0] if args else hint


def optional(name: str) -> bool:
    return type(None) in typing.get_args(typing.get_type_hints(Config)[name])


def coerce(name: str, value: Any) -> Any:
    """Turn a YAML or command-line value into the field's type, or raise ConfigError."""
    if name not in FIELDS:
        raise ConfigError(f"unknown config field '{name}'{closest(name, FIELDS)}; accepted fields: "
                          f"{', '.join(FIELDS)}.")
    kind = base_type(name)
    if value is None:
        if optional(name):
            return None
        raise ConfigError(f"{name} must be given a {kind.__name__}, not null.")
    if isinstance(value, str) and value.lower() in ("none", "null") and optional(name):
        return None
    if kind is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "yes", "1", "false", "no", "0"):
            return value.lower() in ("true", "yes", "1")
        raise ConfigError(f"{name}={value!r} is not accepted; expected true or false.")
    if kind is int:
        if isinstance(value, bool):
            raise ConfigError(f"{name}={value!r} is not accepted; expected a whole number.")
        try:
            number = float(value)
        except (TypeError, ValueError):
            number = float("nan")
        if not number.is_integer():
            raise ConfigError(f"{name}={value!r} is not accepted; expected a whole number.")
        return int(number)
    if kind is float:
        try:
            return float(value)
        except (TypeError, ValueError):
            raise ConfigError(f"{name}={value!r} is not accepted; expected a number.") from None
    return str(value)


def from_dict(values: dict[str, Any], base: Config | None = None) -> Config:
    base = base or Config()
    return base.replace(**{k: coerce(k, v) for k, v in values.items()})


def reference(preset: str | None = None) -> Config:
    """What a run's marks count from: the defaults, or a preset (PRESETS) laid over them."""
    return Config() if preset is None else from_dict(PRESETS[preset])


def load_yaml(path: str, base: Config | None = None) -> Config:
    values = read_yaml(path, "config file")
    if values is None:
        values = {}
    if not isinstance(values, dict):
        raise ConfigError(f"config file {path} must hold a mapping of field: value, not a {type(values).__name__}.")
    return from_dict(values, base)


def to_dict(config: Config) -> dict[str, Any]:
    return dataclasses.asdict(config)


def resolve(config: Config) -> Config:
    """The config with the default that hangs on another field written out: PPN's depth (PPO2 takes none)."""
    return config.replace(depth=PPN_DEFAULT_DEPTH) if config.algo == "ppn" and config.depth is None else config


def save_yaml(config: Config, path: str) -> None:
    """Write the config, resolved, whole or not at all (`files.write_atomically`)."""
    write_atomically(path, yaml.safe_dump(to_dict(resolve(config)), sort_keys=False))
