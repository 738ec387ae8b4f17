"""Config: every validation error is one sentence naming the field, with exit code 2, before anything compiles."""

import os
import re
import subprocess
import sys

import pytest

from ppn_jax import config as cfg
from ppn_jax import program
from ppn_jax.cli import field_groups
from ppn_jax.validation import accepted_range, validate

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run_command(*args, tmp_path=None):
    return subprocess.run([sys.executable, os.path.join(ROOT, "train.py"), *args], capture_output=True, text=True,
                          cwd=tmp_path or ROOT, timeout=120)


BAD = [
    (["--bogus", "1"], "unknown option --bogus; train.py --help lists the options"),
    (["--learning_rat", "1e-3"], "unknown option --learning_rat (did you mean --learning_rate?)"),  # no prefixes
    (["--learnig_rate", "1e-3"], "unknown option --learnig_rate (did you mean --learning_rate?)"),
    (["--task", "hoper"], "task='hoper' is not accepted (did you mean hopper?)"),
    (["--algo", "ppo"], "algo='ppo' is not accepted (did you mean ppo2?)"),
    (["--task", "pong"], "task='pong' is not accepted; expected one of hopper"),
    (["--algo", "dqn"], "algo='dqn' is not accepted"),
    (["--num_minibatches", "7"], "num_minibatches=7 is not accepted; it must divide num_envs * unroll_length = 2048"),
    (["--num_envs", "0"], "num_envs=0 is not accepted; it must be greater than 0"),
    (["--num_envs", "2.5"], "num_envs='2.5' is not accepted; expected a whole number"),
    (["--learning_rate", "fast"], "learning_rate='fast' is not accepted; expected a number"),
    (["--learning_rate", "-1"], "learning_rate=-1.0 is not accepted; it must be greater than 0"),
    (["--gamma", "1.5"], "gamma=1.5 is not accepted; it must be in [0, 1]"),
    (["--alpha_v", "-0.1"], "alpha_v=-0.1 is not accepted; it must be 0 or more"),
    (["--normalize_rewards", "maybe"], "normalize_rewards='maybe' is not accepted; expected true or false"),
    (["--clipping", "tight"], "clipping='tight' is not accepted; expected one of grounded, ungrounded, none"),
    (["--regression_loss", "l1"], "regression_loss='l1' is not accepted"),
    (["--std_mode", "fixed"], "std_mode='fixed' is not accepted"),
    (["--depth", "0"], "depth=0 is not accepted; it must be at least 1"),
    (["--depth", "40"], "is not accepted with unroll_length=32"),
    (["--d_v", "-1"], "d_v=-1 is not accepted; it must be 0 or more"),
    (["--algo", "ppo2", "--depth", "2"], "depth=2 is not accepted with algo=ppo2"),
    (["--network", "baselines"], "network='baselines' is not accepted with algo=ppn"),
    (["--seeds", "0"], "seeds=0 is not accepted; it must be greater than 0"),
    (["--episode_length", "none"], "episode_length='none' is not accepted; expected a whole number"),
    (["--config", "missing.yaml"], "config file missing.yaml does not exist"),
    (["--run_name", "  "], "run_name='  ' is not accepted; it must be a plain directory name"),
    (["--resume", "README.md"], "README.md is a file, not a run directory"),
]


@pytest.mark.parametrize(("args", "message"), BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_value_gives_one_sentence_and_exit_code_2(args, message):
    result = run_command(*args)
    assert result.returncode == 2, result.stderr
    assert message in result.stderr
    assert "Traceback" not in result.stderr and "usage:" not in result.stderr


@pytest.mark.parametrize(("text", "message"), [
    ("task: hopper\nlearning_rat: 0.1\n", "unknown config field 'learning_rat'"),
    ("task: [hopper\n", "does not parse as YAML"),
    ("task: hopper\nlearning_rate: 0.1\nlearning_rate: 0.3\n", "at line 3 (key 'learning_rate' appears twice)"),
    ("task: hopper\n\tlearning_rate: 0.1\n", "does not parse as YAML at line 2"),
    ("- 1\n- 2\n", "must hold a mapping"),
    ("num_epochs: ten\n", "num_epochs='ten' is not accepted; expected a whole number"),
    ("task: null\n", "task must be given a str, not null"),
])
def test_bad_config_file(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    result = run_command("--config", str(path))
    assert result.returncode == 2 and message in result.stderr and "Traceback" not in result.stderr


def test_every_shipped_config_loads_and_validates():
    folder = os.path.join(ROOT, "configs")
    files = [f for f in os.listdir(folder) if f.endswith(".yaml")]
    assert len(files) >= 16
    for name in files:
        validate(cfg.load_yaml(os.path.join(folder, name)))


def test_the_baselines_configs_are_the_preset_on_each_task():
    """configs/baselines/<task>.yaml: OpenAI baselines' configuration (config.PRESETS) on Gymnasium's six tasks that
    baselines publish, 1M steps, nothing else changed."""
    folder = os.path.join(ROOT, "configs", "baselines")
    tasks = set()
    for name in sorted(os.listdir(folder)):
        config = validate(cfg.load_yaml(os.path.join(folder, name)))
        assert config == cfg.reference("baselines").replace(task=config.task, total_steps=1_000_000), name
        tasks.add(config.task)
    assert tasks == {f"gym/{t}-v4:newton4" for t in ("Hopper", "Walker2d", "HalfCheetah", "Swimmer",
                                                    "InvertedPendulum", "InvertedDoublePendulum")}


def test_the_hyperparameters_are_the_traced_fields_and_the_readings_of_every_variant_field():
    traced = {name for name in cfg.FIELDS if cfg.field_kind(name) == "traced"}
    assert set(program.HyperParams._fields) == traced | set(program.VARIANT_READINGS) | set(program.DERIVED)
    # every variant field changes some reading (algo and depth through d_pi, d_v, d_r)
    base = cfg.Config()
    unchosen = {"depth": 5, "d_pi": 3, "d_v": 1, "d_r": 4, "bootstrap_truncation": False,
                "encoder_model_gradients": False}
    for name in (n for n in cfg.FIELDS if cfg.field_kind(n) == "variant"):
        value = unchosen[name] if name in unchosen else next(
            v for v in cfg.FIELDS[name].metadata["choices"] if v != getattr(base, name))
        assert program.hyperparams(base.replace(**{name: value})) != program.hyperparams(base), name
    hp = program.hyperparams(cfg.Config(depth=3, d_v=1, clipping="ungrounded"))
    assert (int(hp.d_pi), int(hp.d_v), int(hp.d_r), bool(hp.clip_heads), bool(hp.ungrounded)) == (3, 1, 3, True, True)


def test_runs_differing_only_in_variant_and_traced_fields_share_a_program():
    ppo2, ppn = cfg.Config(algo="ppo2"), cfg.Config(depth=5, clipping="ungrounded", learning_rate=1e-3, seeds=3)
    program.check_shareable([ppo2, ppn])
    assert program.program_shape([ppo2]) == program.ProgramShape(num_states=1, use_reward=False, ungrounded=False,
                                                         real_state_full=False, stop_encoder_gradients=False)
    assert program.program_shape([ppo2, ppn]) == program.ProgramShape(num_states=6, use_reward=True, ungrounded=True,
                                                              real_state_full=False, stop_encoder_gradients=False)
    ablations = [ppn.replace(depth_weighting="real_state_full"), ppn.replace(encoder_model_gradients=False)]
    program.check_shareable([ppo2, *ablations])
    shape = program.program_shape([ppo2, *ablations])
    assert shape.real_state_full and shape.stop_encoder_gradients
    with pytest.raises(cfg.ConfigError, match="num_envs=32 differs from 64"):
        program.check_shareable([ppo2, ppn.replace(num_envs=32)])


def test_algorithm_defaults():
    assert cfg.Config().depths == (2, 2, 2) and cfg.Config().num_states == 3
    ppo2 = cfg.Config(algo="ppo2")
    assert ppo2.depths == (1, 0, 0) and ppo2.num_states == 1 and ppo2.reward_coef == 0.0
    assert cfg.Config(depth=5, d_v=1).depths == (5, 1, 5)
    assert cfg.Config(total_steps=1_000_000).num_iterations == 490  # 489 iterations rounded up to whole chunks


def test_help_lists_every_field():
    result = run_command("--help")
    assert result.returncode == 0
    for name in cfg.FIELDS:
        assert f"--{name}" in result.stdout
    groups = field_groups()
    assert [name for _, names in groups for name in names] == list(cfg.FIELDS)  # every field in one group, in order
    for title, _ in groups:
        assert f"\n{title}:\n" in result.stdout


def test_each_way_to_start_the_command_is_named_in_its_help():
    result = subprocess.run([sys.executable, "-m", "ppn_jax", "--help"], capture_output=True, text=True, cwd=ROOT,
                            timeout=120)
    assert result.returncode == 0 and result.stdout.startswith("usage: python -m ppn_jax ")
    result = subprocess.run([sys.executable, "-m", "ppn_jax", "--learnig_rate", "1"], capture_output=True,
                            text=True, cwd=ROOT, timeout=120)
    assert result.returncode == 2 and "python -m ppn_jax --help lists the options" in result.stderr


@pytest.mark.parametrize(("changes", "message"), [
    (dict(algo="ppo2", depth_weighting="real_state_full"), "depth_weighting='real_state_full' is not accepted with "
     "algo=ppo2"),
    (dict(algo="ppo2", encoder_model_gradients=False), "encoder_model_gradients=False is not accepted with algo=ppo2"),
    (dict(algo="ppo2", reward_target="standardized"), "reward_target='standardized' is not accepted with algo=ppo2"),
    (dict(depth_weighting="last"), "depth_weighting='last' is not accepted; expected one of mean, real_state_full"),
    (dict(reward_target="raw"), "reward_target='raw' is not accepted; expected one of scaled, standardized"),
])
def test_objective_ablations_are_validated(changes, message):
    with pytest.raises(cfg.ConfigError, match=re.escape(message)):
        validate(cfg.Config(**changes))
    validate(cfg.Config(algo="ppo2", project_states=False))  # the projection is PPO2's encoder's too


def test_config_yaml_holds_ppn_default_depth_and_older_records_without_it_still_resume(tmp_path):
    import yaml

    from ppn_jax import checkpoint
    from ppn_jax.config import Config, load_yaml, resolve, save_yaml, to_dict

    save_yaml(Config(algo="ppn"), str(tmp_path / "config.yaml"))
    assert yaml.safe_load((tmp_path / "config.yaml").read_text())["depth"] == 2
    assert resolve(Config(algo="ppo2")).depth is None  # PPO2 takes no depth
    older = {"config": to_dict(Config(algo="ppn")), "task": Config().task, "seeds": Config().seeds}
    assert older["config"]["depth"] is None
    checkpoint.check_compatible(older, load_yaml(str(tmp_path / "config.yaml")), "run")  # depth 2 is its default
    with pytest.raises(checkpoint.CheckpointError, match="depth=1"):
        checkpoint.check_compatible(older, Config(algo="ppn", depth=1), "run")


def test_each_fields_range_lives_in_its_metadata_is_enforced_and_shown_in_help():
    outside = {"positive": 0, "non_negative": -1, "unit": 1.5}
    ranged = {name: f.metadata["range"] for name, f in cfg.FIELDS.items() if "range" in f.metadata}
    assert {"gamma", "num_envs", "alpha_v", "learning_rate", "eval_every"} <= set(ranged)
    for name, rule in ranged.items():
        value = cfg.coerce(name, str(outside[rule]))
        with pytest.raises(cfg.ConfigError, match=re.escape(f"it must be {accepted_range(name)}")):
            validate(cfg.Config().replace(**{name: value}))
    from ppn_jax import cli

    assert "[traced; default 0.99; in [0, 1]]" in " ".join(cli.build_parser().format_help().split())
