"""Third-party messages that a run does not need, held back exactly: nothing else is filtered.

- mujoco.mjx prints "Failed to import warp: ..." and "Failed to import mujoco_warp: ..." on stdout when it is first
  imported without the optional warp-lang package (its JAX implementation is the one used); stdout carries only a
  command's final JSON line.
- brax warns, when it loads a model, that its pipelines are not actively maintained; its MJX environments are what
  the tasks use.
- orbax logs two absl warnings each time a checkpoint manager is opened read-only, which is how checkpoints are
  read here.
- gloo (the CPU collectives of a multi-process run) prints a "[Gloo] Rank i is connected to ..." line per process
  from native code on stdout, which in a multi-process run goes to stderr (`native_stdout_to_stderr`).
- JAX warns at every os.fork() that forking a multithreaded process may deadlock; imageio starts ffmpeg through
  `subprocess`, whose child runs only exec (nothing that could wait on a lock), so the warning does not apply.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import sys
import threading
import warnings
from collections.abc import Iterator

MJX_IMPORT_LINES = ("Failed to import warp:", "Failed to import mujoco_warp:")
BRAX_MAINTENANCE = r"Brax System, piplines and environments are not actively being maintained"
GLOO_CONNECTED = b"[Gloo] Rank "
JAX_FORK = r"os\.fork\(\) was called"
ORBAX_READ_ONLY = ("CheckpointManagerOptions.read_only=True, setting save_interval_steps=0",
                   "Given directory is read only=")


@contextlib.contextmanager
def mjx_import() -> Iterator[None]:
    """Around the first import of brax (which imports mujoco.mjx): its two warp lines are dropped, any other line it
    prints is passed on to stdout; brax's maintenance warning is held back from here on (`install`)."""
    install()
    captured = io.StringIO()
    with contextlib.redirect_stdout(captured):
        yield
    for line in captured.getvalue().splitlines(keepends=True):
        if not line.startswith(MJX_IMPORT_LINES):
            sys.stdout.write(line)


def native_stdout_to_stderr() -> None:
    """From here on native code's prints to stdout go to stderr (gloo's connection lines dropped), while Python's
    `sys.stdout` keeps the original stdout for the command's JSON line."""
    sys.stdout.flush()
    sys.stdout = os.fdopen(os.dup(1), "w", buffering=1)
    read, write = os.pipe()
    os.dup2(write, 1)
    os.close(write)

    def forward() -> None:
        with os.fdopen(read, "rb") as native:
            for line in native:
                if not line.startswith(GLOO_CONNECTED):
                    os.write(2, line)

    threading.Thread(target=forward, name="native-stdout", daemon=True).start()


@contextlib.contextmanager
def subprocess_fork() -> Iterator[None]:
    """Around a library's `subprocess` start (fork, then exec at once): JAX's fork warning is held back."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=JAX_FORK, category=RuntimeWarning)
        yield


class _OrbaxReadOnlyNotices(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return not str(record.msg).startswith(ORBAX_READ_ONLY)


def install() -> None:
    """Hold back brax's maintenance warning and orbax's read-only notices (idempotent)."""
    warnings.filterwarnings("ignore", message=BRAX_MAINTENANCE, category=UserWarning)
    absl = logging.getLogger("absl")
    if not any(isinstance(f, _OrbaxReadOnlyNotices) for f in absl.filters):
        absl.addFilter(_OrbaxReadOnlyNotices())
