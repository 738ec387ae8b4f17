"""The training command: `python train.py [--config FILE] [--FIELD VALUE ...]` or `--resume RUN_DIR`.

Every config field is an option (its help text is the field's docstring). A bad value or an unusable run
directory ends the program with one sentence on stderr and exit code 2, before anything is compiled or written.
Exit code 1: training stopped at a non-finite loss or parameter. Ctrl-C or SIGTERM: a checkpoint is saved and the
command exits with 0, saying how to resume.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import NoReturn

from ppn_jax.config import FIELDS, Config, ConfigError, coerce, field_help, field_kind, load_yaml, validate


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="train.py",
        description="Train PPN or PPO2 on an MJX task. Defaults: PPN (d=2) on inverted_pendulum, 1M steps.",
        argument_default=argparse.SUPPRESS,
    )
    parser.add_argument("--config", metavar="FILE", help="YAML file of field: value; options below override it.")
    parser.add_argument("--resume", metavar="RUN_DIR",
                        help="Continue a run from its newest checkpoint (only a few fields may be overridden).")
    defaults = Config()
    for name in FIELDS:
        parser.add_argument(
            f"--{name}",
            metavar="VALUE",
            help=f"{field_help(name)} [{field_kind(name)}; default {getattr(defaults, name)!r}]",
        )
    return parser


def parse(argv: list[str] | None = None) -> tuple[Config, str | None]:
    """(validated config, run directory to resume or None)."""
    from ppn_jax.runner import resume_config

    args = vars(build_parser().parse_args(argv))
    config_file = args.pop("config", None)
    resume_dir = args.pop("resume", None)
    overrides = {name: coerce(name, value) for name, value in args.items()}
    if resume_dir is not None:
        if config_file:
            raise ConfigError("--config cannot be combined with --resume; the run's own config.yaml is used.")
        return validate(resume_config(resume_dir, overrides)), resume_dir
    config = load_yaml(config_file) if config_file else Config()
    return validate(config.replace(**overrides)), None


def exit_with(code: int) -> NoReturn:
    """Exit the command; once it has touched checkpoints, the way checkpoint.exit_command says (it skips the
    interpreter's shutdown after a failed restore), before that plainly, without importing orbax."""
    checkpoint = sys.modules.get("ppn_jax.checkpoint")
    if checkpoint is not None:
        checkpoint.exit_command(code)
    sys.exit(code)


def main(argv: list[str] | None = None) -> int:
    try:
        config, resume_dir = parse(argv)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    from ppn_jax.checkpoint import CheckpointError, quiet_logs
    from ppn_jax.runner import NonFiniteError, RunInterrupted, train_run

    quiet_logs()

    try:
        summary = train_run(config, resume_dir)
    except CheckpointError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except NonFiniteError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    except RunInterrupted as e:
        print(e, file=sys.stderr)
        return 0
    print(json.dumps({k: summary[k] for k in ("run_dir", "mean_return", "std_return", "train_s")}))
    return 0
