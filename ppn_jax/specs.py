"""Sweep specs: a YAML file of runs, read and checked into validated run configs, each named by what it changes.

`python -m ppn_jax.sweep SPEC.yaml [--minutes M] [--only NAME ...] [--results DIR] [--runs_dir DIR]`. A spec:

    name: baseline                 # results land in <results>/<name>/<run>.json
    results: results               # committed: final returns and learning curves per run
    runs_dir: runs/sweeps          # run directories with checkpoints (not committed)
    preset: baselines              # optional: every run starts from config.PRESETS[preset], named by what it changes
    common: {total_steps: 1000000, seeds: 15, eval_episodes: 10}
    tasks: [hopper, walker2d]      # optional: every task x every variant
    variants: [{algo: ppo2}, {algo: ppn, depth: 1}, {algo: ppn, depth: 2}]
    runs: [{task: inverted_double_pendulum, algo: ppn, depth: 2, seeds: 5}]   # optional: explicit runs
    share_programs: true           # default: runs that differ only in variant and traced fields train together
    ablation: {modes: [mpc, trajectory, repeat], episodes: 10}   # optional: the transition ablation
"""

from __future__ import annotations

import os
from typing import Any

from ppn_jax import tasks
from ppn_jax.config import (
    PPN_DEFAULT_ALPHA_R,
    PRESETS,
    Config,
    ConfigError,
    from_dict,
    reference,
)
from ppn_jax.files import read_yaml
from ppn_jax.validation import validate

# Fields that, set away from their defaults, mark a run as a variant of the objective: the part they add to a
# sweep run's name and to its label in the report (each a format string of the field's value, or, for a boolean,
# the two parts for each value).
OPTION_MARKS = {
    "num_envs": ("e{}", "{} envs"),  # LAYOUT_FIELDS: counted from the sweep spec's layout (`options`)
    "unroll_length": ("n{}", "{}-step segments"),
    "alpha_v": ("av{:g}", "alpha_v={:g}"),
    "alpha_r": ("ar{:g}", "alpha_r={:g}"),
    "depth_weighting": ("realfull", "real state full weight"),
    "encoder_model_gradients": ("encstop", "no model gradients into the encoder"),
    "reward_target": ("rstd", "standardised reward target"),
    "regression_loss": ("{}", "{} loss"),
    "project_states": ("noproj", "no projection"),
    "reset_states": ("{}", "reset_states={}"),
    "std_mode": ("{}std", "{} std"),
    "network_init": ("{}", "{} init"),
    "advantage_scope": ("{}adv", "advantages standardised per {}"),
    "bootstrap_truncation": {False: ("notrunc", "time limits treated as terminations"),
                             True: ("trunc", "time limits bootstrapped")},
}


# The marks of a run's env layout, which count from its sweep spec's layout rather than from the defaults.
LAYOUT_FIELDS = ("num_envs", "unroll_length")


def option_mark(name: str, value: Any) -> tuple[str, str]:
    """(the run-name part, the label part) of a field of OPTION_MARKS set to a value."""
    mark = OPTION_MARKS[name]
    if isinstance(mark, dict):  # a boolean that a preset may set either way
        return mark[value]
    return mark[0].format(value), mark[1].format(value)


SPEC_KEYS = ("name", "results", "runs_dir", "share_programs", "ablation", "preset", "common", "tasks", "variants",
             "runs")
ABLATION_KEYS = ("modes", "episodes")


def options(config: Config, preset: str | None = None, spec_layout: tuple[int, int] | None = None) -> dict[str, Any]:
    """The fields of OPTION_MARKS that the config sets away from the reference (alpha_r: away from PPN's 1.0), and
    its layout (num_envs, unroll_length) where it differs from its spec's (`spec_layout`)."""
    default = reference(preset)
    out = {name: getattr(config, name) for name in OPTION_MARKS if name not in LAYOUT_FIELDS
           and getattr(config, name) != getattr(default, name)}
    if "alpha_r" in out and (config.algo == "ppo2" or config.reward_coef == PPN_DEFAULT_ALPHA_R):
        del out["alpha_r"]
    if spec_layout is not None and layout(config) != spec_layout:
        out = {**dict(zip(LAYOUT_FIELDS, layout(config), strict=True)), **out}
    return out


def layout(config: Config) -> tuple[int, int]:
    """(envs, steps per env): how a run lays out its batch."""
    return config.num_envs, config.unroll_length


def run_name(config: Config, preset: str | None = None, spec_layout: tuple[int, int] | None = None) -> str:
    """task_algo[_preset][_depths][_network][_options][_seedS], the options as `options` finds them."""
    name = f"{tasks.slug(config.task)}_{config.algo}"
    if preset is not None:
        name += f"_{preset}"
    if config.algo == "ppn":
        d_pi, d_v, d_r = config.depths
        name += f"_d{d_pi}" if d_pi == d_v == d_r else f"_dpi{d_pi}_dv{d_v}_dr{d_r}"
        if config.clipping != "grounded":
            name += f"_{config.clipping}"
    if config.network != reference(preset).network:
        name += f"_{config.network}"
    for field_name, value in options(config, preset, spec_layout).items():
        name += f"_{option_mark(field_name, value)[0]}"
    if config.seed:  # more seeds of a run already in the spec: its result is merged with the first seeds'
        name += f"_seed{config.seed}"
    return name


def load_spec(path: str, results: str | None = None, runs_dir: str | None = None
              ) -> tuple[dict[str, Any], list[Config]]:
    """The spec and its validated run configs (ConfigError with one sentence for anything wrong); `results` and
    `runs_dir`, where given, replace the spec's folders."""
    spec = read_yaml(path, "sweep spec") or {}
    if not isinstance(spec, dict):
        raise ConfigError(f"sweep spec {path} must be a mapping of keys ({', '.join(SPEC_KEYS)}), not a "
                          f"{type(spec).__name__}.")
    unknown = sorted(set(spec) - set(SPEC_KEYS))
    if unknown:
        raise ConfigError(f"unknown sweep spec key '{unknown[0]}'; accepted keys: {', '.join(SPEC_KEYS)}.")
    spec.setdefault("name", os.path.splitext(os.path.basename(path))[0])
    spec.setdefault("results", "results")
    spec.setdefault("runs_dir", os.path.join("runs", "sweeps"))
    spec.update({k: v for k, v in (("results", results), ("runs_dir", runs_dir)) if v is not None})
    for key in ("name", "results", "runs_dir"):
        if not isinstance(spec[key], str) or not spec[key]:
            raise ConfigError(f"sweep spec {path}: {key} must be a non-empty string, not {spec[key]!r}.")
    if "/" in spec["name"] or spec["name"] in (".", ".."):
        raise ConfigError(f"sweep spec {path}: name {spec['name']!r} must be a plain name, without '/'.")
    common = _shaped(path, spec, "common", dict, "a mapping of field: value")
    tasks = _shaped(path, spec, "tasks", list, "a list of task names")
    variants = _shaped(path, spec, "variants", list, "a list of mappings of field: value") or [{}]
    runs = _shaped(path, spec, "runs", list, "a list of mappings of field: value")
    for key, items in (("tasks", tasks), ("variants", variants), ("runs", runs)):
        kind = str if key == "tasks" else dict
        bad = [item for item in items if not isinstance(item, kind)]
        if bad:
            raise ConfigError(f"sweep spec {path}: every entry of {key} must be a "
                              f"{'task name' if kind is str else 'mapping of field: value'}, not {bad[0]!r}.")
    entries = [{"task": t, **v} for t in tasks for v in variants] + runs
    if not entries:
        raise ConfigError(f"sweep spec {path} names no runs (give tasks and variants, or runs).")
    ablation = spec.get("ablation")
    if ablation is not None:
        spec["ablation"] = _ablation(path, ablation)
    preset = spec.get("preset")
    if preset is not None and preset not in PRESETS:
        raise ConfigError(f"sweep spec {path}: preset {preset!r} is not one of {', '.join(PRESETS)}.")
    configs = []
    try:
        spec_layout = layout(from_dict({**(PRESETS[preset] if preset else {}), **common}))
    except ConfigError as e:
        raise ConfigError(f"sweep spec {path}, common: {e}") from None
    for entry in entries:
        try:
            config = validate(from_dict({**(PRESETS[preset] if preset else {}), **common, **entry}))
        except ConfigError as e:
            raise ConfigError(f"sweep spec {path}, run {entry}: {e}") from None
        configs.append(config.replace(run_dir=os.path.join(spec["runs_dir"], spec["name"]),
                                      run_name=run_name(config, preset, spec_layout)))
    spec["layout"] = spec_layout
    names = [c.run_name for c in configs]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ConfigError(f"sweep spec {path} lists run {duplicates[0]} twice.")
    return spec, configs


def _shaped(path: str, spec: dict[str, Any], key: str, kind: type, what: str):
    """spec[key] if it has the right shape (absent or null: empty), else ConfigError."""
    value = spec.get(key)
    if value is None:
        return kind()
    if not isinstance(value, kind):
        raise ConfigError(f"sweep spec {path}: {key} must be {what}, not {type(value).__name__} {value!r}.")
    return value


def _ablation(path: str, ablation: Any) -> dict[str, Any]:
    """The spec's transition ablation as {modes, episodes}, or ConfigError."""
    from ppn_jax.evaluate import MODES

    usage = (f"sweep spec {path} has an ablation it cannot run; give {{modes: [a subset of {', '.join(MODES)}], "
             "episodes: N >= 1}.")
    if not isinstance(ablation, dict) or set(ablation) - set(ABLATION_KEYS):
        raise ConfigError(usage)
    modes, episodes = ablation.get("modes", list(MODES)), ablation.get("episodes", 10)
    if (not isinstance(modes, list) or not set(modes) <= set(MODES) or isinstance(episodes, bool)
            or not isinstance(episodes, int) or episodes < 1):
        raise ConfigError(usage)
    return {"modes": modes, "episodes": episodes}
