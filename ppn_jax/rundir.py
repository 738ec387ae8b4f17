"""A run directory belongs to one run: claiming it (new, replaced or resumed), its lock, what a resume may change,
and filesystem errors.

A training process holds an exclusive lock on the directory itself (`fcntl.flock` on its descriptor, so no file is
added) for the run's life, so a second process on the same directory is refused at once; the kernel drops the lock
when the process ends, however it ends. A new run refuses a directory that already holds a run unless told to
replace it, which clears the directory first. Every filesystem refusal (read-only, not a directory, no space, no
permission) becomes one `RunDirError` sentence naming the path. Host side only: nothing here imports JAX, so the
command checks a run directory before it loads JAX.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import shutil
from collections.abc import Iterator

from ppn_jax.config import FIELDS, Config, ConfigError, load_yaml

CONFIG_FILE = "config.yaml"

# Fields a resumed run may change (train.py --resume and a sweep alike): none changes the compiled shapes, the
# algorithm or the seeds.
RESUMABLE_FIELDS = ("total_steps", "progress", "tensorboard", "wandb", "eval_episodes", "eval_every",
                    "checkpoint_every", "keep_checkpoints", "parallel", "num_devices", "unroll_depth",
                    "minibatch_gather", "compilation_cache")


class RunDirError(Exception):
    """A run directory that cannot be used or written; the message is one sentence for the user."""


def describe_os_error(e: OSError, path: str | None = None) -> str:
    """'PATH: reason' for an OSError, naming the path the error carries (or `path`)."""
    where = e.filename or path or "a file of the run"
    reason = {
        errno.ENOSPC: "no space left on the device",
        errno.EROFS: "the file system is read-only",
        errno.EACCES: "permission denied",
        errno.EPERM: "permission denied",
        errno.ENOTDIR: "a path component is a file, not a directory",
        errno.EEXIST: "it exists and is not a directory",
        errno.EDQUOT: "the disk quota is exceeded",
    }.get(e.errno, e.strerror or str(e))
    return f"{where}: {reason}"


def saved_config(run_dir: str) -> Config:
    """The config.yaml of an existing run; ConfigError if there is none."""
    if os.path.exists(run_dir) and not os.path.isdir(run_dir):
        raise ConfigError(f"{run_dir} is a file, not a run directory.")
    if not os.path.isdir(run_dir):
        raise ConfigError(f"run directory {run_dir} does not exist.")
    path = os.path.join(run_dir, CONFIG_FILE)
    if not os.path.exists(path):
        raise ConfigError(f"{run_dir} is not a run directory: it has no {CONFIG_FILE}.")
    return load_yaml(path)


def check_resume_changes(saved: Config, wanted: Config, run_dir: str) -> None:
    """ConfigError naming the first field that `wanted` changes against the run's saved config but a resume may
    not change."""
    for name in FIELDS:
        if name in RESUMABLE_FIELDS or getattr(saved, name) == getattr(wanted, name):
            continue
        raise ConfigError(
            f"{name}={getattr(wanted, name)!r} differs from {getattr(saved, name)!r} in {run_dir}'s {CONFIG_FILE}; a "
            f"resumed run may change only {', '.join(RESUMABLE_FIELDS)} (others would change the compiled program, "
            "the algorithm or the seeds)."
        )


def resume_config(run_dir: str, overrides: dict) -> Config:
    """The config of an existing run with the allowed overrides; ConfigError for anything else. The compilation
    cache is the user's own setting (the override, else the default), never the folder the run directory names:
    the cache holds executables that this process would run."""
    saved = saved_config(run_dir).replace(compilation_cache=Config().compilation_cache)
    refused = sorted(set(overrides) - set(RESUMABLE_FIELDS))
    if refused:
        raise ConfigError(
            f"{refused[0]} cannot be changed when resuming (it would change the compiled program or the "
            f"algorithm); a resume accepts only {', '.join(RESUMABLE_FIELDS)}."
        )
    return saved.replace(**overrides)


def holds_run(path: str) -> bool:
    """Whether the directory holds anything of a run (config, metrics, checkpoints, summary ...)."""
    return os.path.isdir(path) and bool(os.listdir(path))


def _clear(path: str) -> None:
    for name in os.listdir(path):
        full = os.path.join(path, name)
        if os.path.isdir(full) and not os.path.islink(full):
            shutil.rmtree(full)
        else:
            os.remove(full)


class Lock:
    """The exclusive lock of one run directory, held until `release` (or the process's end)."""

    def __init__(self, path: str, created: bool = False):
        self.path, self.created, self.elsewhere = path, created, False
        try:
            self._fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
        except OSError as e:
            raise RunDirError(f"cannot use run directory {describe_os_error(e, path)}.") from None
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self._fd)
            raise RunDirError(f"run directory {path} is in use by another training process; wait for it to end, "
                              "or choose another --run_name (run_name=... in Python).") from None

    @classmethod
    def held_elsewhere(cls, path: str) -> Lock:
        """A directory that process 0 of this multi-process run holds and tidies: here release and abandon do
        nothing."""
        lock = cls.__new__(cls)
        lock.path, lock.created, lock.elsewhere, lock._fd = path, False, True, None
        return lock

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor drops the flock
            self._fd = None

    def abandon(self, discard: bool = False) -> None:
        """Release, first removing what was written since the claim when `discard` (a new run's directory, which
        held no run); the directory itself goes too if this claim created it."""
        if self.elsewhere:
            return
        if discard:
            with contextlib.suppress(OSError):
                _clear(self.path)
        self.release()
        if self.created and not holds_run(self.path):
            with contextlib.suppress(OSError):
                os.rmdir(self.path)


def claim(path: str, mode: str) -> Lock:
    """Create (if needed) and lock a run directory for a run that is `mode`:

    - 'new': the directory must not hold another run (RunDirError otherwise: nothing is touched);
    - 'replace': whatever it holds is removed first (`--overwrite`, or a sweep run restarting without a checkpoint);
    - 'resume': it must exist; nothing is removed.
    """
    if mode not in ("new", "replace", "resume"):
        raise ValueError(f"unknown claim mode {mode!r}")
    if mode == "resume" and not os.path.isdir(path):
        raise RunDirError(f"run directory {path} does not exist.")
    if os.path.exists(path) and not os.path.isdir(path):
        raise RunDirError(f"run directory {path} is a file, not a directory.")
    created = not os.path.exists(path)
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as e:
        raise RunDirError(f"cannot create run directory {describe_os_error(e, path)}.") from None
    lock = Lock(path, created)
    try:
        if mode == "new" and holds_run(path):
            raise RunDirError(f"run directory {path} already holds a run; resume it with --resume {path} "
                              f"(resume_dir={path!r} in Python), replace it with --overwrite (overwrite=True), or "
                              "choose another --run_name (run_name=...).")
        if mode == "replace":
            _clear(path)
        if not os.access(path, os.W_OK):
            raise RunDirError(f"cannot write to run directory {path}: permission denied or read-only.")
    except OSError as e:
        lock.abandon()
        raise RunDirError(f"cannot prepare run directory {describe_os_error(e, path)}.") from None
    except RunDirError:
        lock.abandon()
        raise
    return lock


def claim_unique(path: str) -> Lock:
    """Create and lock a new run directory at `path`, or at `path-2`, `path-3`, ... where that is taken: each
    candidate is made with one mkdir, which exactly one of several processes starting together wins."""
    parent = os.path.dirname(path) or "."
    try:
        os.makedirs(parent, exist_ok=True)
    except OSError as e:
        raise RunDirError(f"cannot create run directory {describe_os_error(e, parent)}.") from None
    for k in range(1, 10_000):
        candidate = path if k == 1 else f"{path}-{k}"
        try:
            os.mkdir(candidate)
        except FileExistsError:
            continue
        except OSError as e:
            raise RunDirError(f"cannot create run directory {describe_os_error(e, candidate)}.") from None
        return Lock(candidate, created=True)
    raise RunDirError(f"cannot create run directory {path}: 10,000 runs of that name exist already.")


def claim_runs(requests: list[tuple[str, str]]) -> list[Lock]:
    """Lock every run's directory for this process, each request a (path, mode): "unique" (a default name, made
    unique even within one second), or a `claim` mode. On failure the locks taken are given up and nothing is left
    behind.

    In a multi-process run process 0 claims the directories and tells the others their paths (or its error), so
    that every process trains into the same directories and only one holds them."""
    from ppn_jax import distributed

    if not distributed.is_multiprocess():
        return _claim_here(requests)
    if distributed.is_primary():
        try:
            locks = _claim_here(requests)
            answer = "\0".join(["ok", *(lock.path for lock in locks)])
        except RunDirError as e:
            answer = f"error\0{e}"
        shared = distributed.broadcast_text(answer)
    else:
        shared = distributed.broadcast_text("")
    status, *rest = shared.split("\0")
    if status == "error":
        raise RunDirError(rest[0])
    return locks if distributed.is_primary() else [Lock.held_elsewhere(path) for path in rest]


def _claim_here(requests: list[tuple[str, str]]) -> list[Lock]:
    locks: list[Lock] = []
    try:
        for path, mode in requests:
            locks.append(claim_unique(path) if mode == "unique" else claim(path, mode))
    except RunDirError:
        for lock in locks:
            lock.abandon()
        raise
    return locks


@contextlib.contextmanager
def writing(what: str) -> Iterator[None]:
    """Turn an OSError while writing `what` into a RunDirError naming the path and the reason."""
    try:
        yield
    except OSError as e:
        raise RunDirError(f"could not write {what} ({describe_os_error(e)}).") from None
