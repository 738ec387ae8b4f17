"""The training command: `python train.py [--config FILE] [--FIELD VALUE ...]` or `--resume RUN_DIR`.

Every config field is an option (its help text is the field's docstring). A bad value or an unusable run
directory ends the program with one sentence on stderr and exit code 2, before anything is compiled or written; a
new run refuses a directory that holds another unless `--overwrite` is given. Exit code 1: training stopped at a
non-finite loss or parameter, the file system refused a write (the message names the last good checkpoint), or
the device ran out of memory (a new run's directory is then removed, unless it saved a checkpoint).
Ctrl-C or SIGTERM: a checkpoint is saved and the command exits with 0, saying how to resume.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
from typing import NamedTuple, NoReturn

from ppn_jax.config import (
    FIELDS,
    Config,
    ConfigError,
    base_type,
    coerce,
    field_help,
    field_kind,
    load_yaml,
    optional,
)
from ppn_jax.distributed import Placement, placement
from ppn_jax.errors import CommandParser
from ppn_jax.process import prepare_process
from ppn_jax.rundir import RunDirError, holds_run, resume_config
from ppn_jax.runlog import CURVE_FILE, count, run_path, strict
from ppn_jax.tasks import listing
from ppn_jax.validation import accepted_range, validate

# The fields' groups, in the order the schema lists them: each group starts at its first field.
GROUP_STARTS = (("task and network", "task"), ("sizes", "num_envs"), ("devices", "parallel"),
                ("algorithm: depths, coefficients, clipping, losses", "depth"), ("optimisation", "learning_rate"),
                ("policy standard deviation", "std_mode"), ("normalisation", "normalize_observations"),
                ("run and logging", "seed"))


def field_groups() -> list[tuple[str, list[str]]]:
    """(group title, its fields) in the schema's order, for --help."""
    starts = {first: title for title, first in GROUP_STARTS}
    groups: list[tuple[str, list[str]]] = []
    for name in FIELDS:
        if name in starts:
            groups.append((starts[name], []))
        groups[-1][1].append(name)
    return groups


def command_name() -> str:
    """What the user typed to run this command, for its help and messages."""
    name = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else "train.py"
    return "python -m ppn_jax" if name == "__main__.py" else name


def build_parser() -> CommandParser:
    parser = CommandParser(
        prog=command_name(),
        description="Train PPN or PPO2 on an MJX task. Defaults: PPN (d=2) on inverted_pendulum, 100K steps.",
        argument_default=argparse.SUPPRESS,
    )
    parser.add_argument("--config", metavar="FILE", help="YAML file of field: value; options below override it.")
    parser.add_argument("--resume", metavar="RUN_DIR",
                        help="Continue a run from its newest checkpoint (only a few fields may be overridden).")
    parser.add_argument("--list_tasks", action="store_true",
                        help="Print every name --task takes (brax's MJX tasks, MuJoCo Playground's) and exit.")
    parser.add_argument("--coordinator", metavar="HOST:PORT",
                        help="A multi-process run: process 0's address, which every process is given (with "
                        "--num_processes and --process_id; python -m ppn_jax.launch sets them on one machine).")
    parser.add_argument("--num_processes", metavar="INT", type=int, help="A multi-process run: how many processes.")
    parser.add_argument("--process_id", metavar="INT", type=int, help="A multi-process run: this process's id, "
                        "0 to num_processes - 1; process 0 writes the run directory.")
    parser.add_argument("--overwrite", action="store_true",
                        help="Replace what the run directory holds with this new run (without it, a new run refuses "
                        "a directory that holds one).")
    defaults = Config()
    for title, names in field_groups():
        group = parser.add_argument_group(title)
        for name in names:
            group.add_argument(
                f"--{name}",
                metavar=accepted(name),
                help=f"{field_help(name)} [{field_kind(name)}; default {getattr(defaults, name)!r}"
                     + (f"; {accepted_range(name)}" if accepted_range(name) else "") + "]",
            )
    return parser


def accepted(name: str) -> str:
    """What a field takes, for --help: its choices, or its type (and 'none' where it may be left unset). The
    values are parsed and checked by `config` itself, so a wrong one gets our one-sentence message."""
    f = FIELDS[name]
    if "metavar" in f.metadata:
        return f.metadata["metavar"]
    if "choices" in f.metadata:
        return "{" + ",".join(f.metadata["choices"]) + "}"
    kind = {int: "INT", float: "FLOAT", bool: "{true,false}", str: "TEXT"}[base_type(name)]
    return f"{kind}|none" if optional(name) else kind


def join_values(argv: list[str]) -> list[str]:
    """`--field -1e-3` as `--field=-1e-3`: argparse takes a value starting with '-' for an option unless it looks
    like a plain negative number, and '-1e-3' or '-inf' does not."""
    out: list[str] = []
    for token in argv:
        if out and out[-1].startswith("--") and "=" not in out[-1] and token.startswith("-"):
            try:
                float(token)
            except ValueError:
                pass
            else:
                out[-1] = f"{out[-1]}={token}"
                continue
        out.append(token)
    return out


class Command(NamedTuple):
    config: Config  # validated
    resume_dir: str | None  # the run directory to resume, or None for a new run
    overwrite: bool  # whether a new run may replace what its directory holds
    placement: Placement | None  # this process's place in a multi-process run, None for one process


def parse(argv: list[str] | None = None) -> Command:
    """The command line, checked: ConfigError or RunDirError with one sentence."""
    argv = sys.argv[1:] if argv is None else argv
    args = vars(build_parser().parse_args(join_values(argv)))
    try:
        where = placement(args.pop("coordinator", None), args.pop("num_processes", None), args.pop("process_id", None))
    except ValueError as e:
        raise ConfigError(str(e)) from None
    config_file = args.pop("config", None)
    resume_dir = args.pop("resume", None)
    overwrite = args.pop("overwrite", False)
    overrides = {name: coerce(name, value) for name, value in args.items()}
    if resume_dir is not None:
        if config_file:
            raise ConfigError("--config cannot be combined with --resume; the run's own config.yaml is used.")
        if overwrite:
            raise ConfigError("--overwrite cannot be combined with --resume, which continues the run it names.")
        return Command(validate(resume_config(resume_dir, overrides)), resume_dir, False, where)
    config = validate((load_yaml(config_file) if config_file else Config()).replace(**overrides))
    if config.run_name is not None and not overwrite:  # before JAX loads; training claims the directory for good
        path = run_path(config)
        if os.path.exists(path) and not os.path.isdir(path):
            raise RunDirError(f"run directory {path} is a file, not a directory.")
        if holds_run(path):
            raise RunDirError(f"run directory {path} already holds a run; resume it with --resume {path}, replace "
                              "it with --overwrite, or choose another --run_name.")
    return Command(config, None, overwrite, where)


def exit_with(code: int) -> NoReturn:
    """Exit the command; once it has touched checkpoints, the way checkpoint.exit_command says (it skips the
    interpreter's shutdown after a failed restore), before that plainly, without importing orbax."""
    checkpoint = sys.modules.get("ppn_jax.checkpoint")
    if checkpoint is not None:
        checkpoint.exit_command(code)
    sys.exit(code)


def entry() -> NoReturn:
    """The `ppn-train` command (and `python -m ppn_jax`, `python train.py`)."""
    exit_with(main())


def main(argv: list[str] | None = None) -> int:
    prepare_process()
    argv = sys.argv[1:] if argv is None else argv
    if "--list_tasks" in argv:
        print(listing())
        return 0
    try:
        config, resume_dir, overwrite, where = parse(argv)
    except (ConfigError, RunDirError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    from ppn_jax.distributed import is_primary, lost_peer, start

    if where is not None:  # gloo prints from native code to stdout; stdout carries only the JSON line
        from ppn_jax.quiet import native_stdout_to_stderr

        native_stdout_to_stderr()
    start(where)  # before anything asks JAX for its devices
    from ppn_jax.checkpoint import CheckpointError, check_resumes
    from ppn_jax.errors import NonFiniteError, OutOfMemory, RunInterrupted, WriteFailed
    from ppn_jax.parallel import gpu_unused
    from ppn_jax.runner import train_run
    from ppn_jax.tasks import make_env

    try:
        check_resumes([config], [resume_dir])
        make_env(config.task)  # a Playground name is known only to Playground's registry
    except (ConfigError, CheckpointError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2

    unused = gpu_unused()
    if unused:
        print(f"warning: {unused}", file=sys.stderr)
    steps = config.num_iterations * config.batch_size
    if steps != config.total_steps and is_primary():
        print(f"total_steps={config.total_steps} rounded up to {steps:,} env steps per agent: whole chunks of "
              f"iterations_per_chunk={config.iterations_per_chunk} iterations of num_envs x unroll_length = "
              f"{config.batch_size} steps.", file=sys.stderr)

    try:
        summary = train_run(config, resume_dir, overwrite=overwrite)
    except (ConfigError, CheckpointError, RunDirError) as e:  # found before training: nothing was changed
        print(f"error: {e}", file=sys.stderr)
        return 2
    except (NonFiniteError, WriteFailed, OutOfMemory) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    except RunInterrupted as e:
        if is_primary():
            print(e, file=sys.stderr)
        return 0
    except Exception as e:
        if lost_peer(e) is None:
            raise
        print(f"error: {lost_peer(e)}", file=sys.stderr)
        # The interpreter's shutdown would wait on the lost process's coordination service and then abort
        # (exit 134 with a C++ trace): this process is done, so it ends here with the promised code.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(1)
    if is_primary():
        print(closing_lines(config, summary), file=sys.stderr)
        keys = ("run_dir", "mean_return", "std_return", "eval_mean_return", "eval_std_return", "train_s")
        print(json.dumps(strict({k: summary.get(k) for k in keys})))
    return 0


def closing_lines(config: Config, summary: dict) -> str:
    """What a finished run says last: its returns, where its curve is, and the commands a user runs next."""
    run = summary["run_dir"]
    lines = ["no episode ended during training" if summary.get("mean_return") is None else
             f"training return {summary['mean_return']:.1f} +- {summary['std_return']:.1f} over "
             f"{count(config.seeds, 'seed')} (the episodes of the last 10 iterations)"]
    if summary.get("eval_mean_return") is not None:
        lines.append(f"evaluation return {summary['eval_mean_return']:.1f} +- {summary['eval_std_return']:.1f} "
                     f"(deterministic, {config.eval_episodes} episodes per seed)")
    replay = " --render          # replay the policy (HTML, MP4)"
    if config.task == "toy_balance":  # nothing to draw
        replay = "          # evaluate the policy again"
    lines += [f"learning curve: {os.path.join(run, CURVE_FILE)}", "next:",
              f"  python -m ppn_jax.evaluate {run}{replay}",
              f"  python train.py --resume {run} --total_steps {2 * config.num_iterations * config.batch_size}"
              "   # train it further"]
    if config.tensorboard:
        viewer = "" if shutil.which("tensorboard") else "   # the viewer: pip install 'ppn_jax[tensorboard]'"
        lines.append(f"  tensorboard --logdir {os.path.join(run, 'tensorboard')}{viewer}")
    return "\n".join(lines)
