"""The errors a user gets, each one sentence: a value not accepted (exit code 2 at the command line), and the ways a
training run stops early; and the commands' parser, which never guesses an option from its prefix and answers an
unknown one with the closest accepted name."""

from __future__ import annotations

import argparse
import difflib
import sys
from collections.abc import Iterable
from typing import NoReturn


class ConfigError(ValueError):
    """A configuration value (or a task, or an environment object) that is not accepted; the message is one
    sentence for the user."""


class RunInterrupted(Exception):
    """Stopped by a signal or a callback after saving a checkpoint; the message says how to resume."""

    def __init__(self, reason: str, iteration: int, run_dirs: list[str]):
        resume = " and ".join(f"python train.py --resume {d}" for d in run_dirs)
        super().__init__(f"stopped by {reason} after iteration {iteration}; checkpoint saved. Resume with: {resume}")
        self.reason, self.iteration, self.run_dirs = reason, iteration, run_dirs


class WriteFailed(Exception):
    """The file system refused a write during training; the message names the path and the last good checkpoint."""


class OutOfMemory(Exception):
    """The device had too little memory for the program (XLA's RESOURCE_EXHAUSTED), in one sentence."""

    def __init__(self, error: BaseException):
        first_line = str(error).strip().splitlines()[0][:200]
        super().__init__(f"the device ran out of memory ({first_line}); lower num_envs, unroll_length or seeds, or "
                         "spread the program over more devices (parallel, num_devices)")

    @staticmethod
    def matches(error: BaseException) -> bool:
        return isinstance(error, RuntimeError) and "RESOURCE_EXHAUSTED" in str(error)


class NonFiniteError(Exception):
    """A loss or a parameter of the run in `run_dir` became NaN or infinite."""

    def __init__(self, message: str, run_dir: str):
        super().__init__(message)
        self.run_dir = run_dir


def closest(word: str, accepted: Iterable[str]) -> str:
    """' (did you mean X?)' for the accepted name closest to `word`, or '' where none is close."""
    match = difflib.get_close_matches(word, list(accepted), n=1, cutoff=0.6)
    return f" (did you mean {match[0]}?)" if match else ""


class TypedHelpFormatter(argparse.HelpFormatter):
    """Help that names each option's type (INT, FLOAT, TEXT) and its default, unless its help already says one."""

    def _get_default_metavar_for_optional(self, action: argparse.Action) -> str:
        return {int: "INT", float: "FLOAT"}.get(action.type, "TEXT")

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if action.default not in (None, False, argparse.SUPPRESS) and "default" not in text and action.option_strings:
            text += f" (default: {action.default})"
        return text


class CommandParser(argparse.ArgumentParser):
    """argparse without prefix matching (`--learning_rat` is refused, not read as `--learning_rate`), whose errors
    are one sentence with a suggestion instead of the usage text, and whose help names types and defaults."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", TypedHelpFormatter)
        super().__init__(*args, allow_abbrev=False, **kwargs)

    def _options(self) -> list[str]:
        return [s for action in self._actions for s in action.option_strings if s.startswith("--")]

    def parse_args(self, args=None, namespace=None):
        parsed, unknown = self.parse_known_args(args, namespace)
        for token in unknown:
            if token.startswith("-"):
                option = token.split("=", 1)[0]
                self.error(f"unknown option {option}{closest(option, self._options())}; "
                           f"{self.prog} --help lists the options.")
        if unknown:
            self.error(f"unexpected argument {unknown[0]!r}; {self.prog} --help lists the options.")
        return parsed

    def error(self, message: str) -> NoReturn:
        print(f"error: {message}", file=sys.stderr)
        sys.exit(2)
