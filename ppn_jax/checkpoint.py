"""Checkpoints of the whole training state (every seed) with orbax: save, find, restore, check.

A checkpoint holds the `TrainState` of all vmapped agents (parameters, optimiser state, normaliser statistics, RNG
keys, env states, counters, hyperparameters) and a JSON record of what made it (the config, task and sizes).
Orbax writes each into a temporary folder and renames it when complete, so a save killed midway leaves no folder
that looks like a checkpoint; only committed steps are listed.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import re
import sys
import threading
from collections.abc import Iterator
from typing import Any, NoReturn

import jax
import numpy as np
import orbax.checkpoint as ocp

from ppn_jax import parallel, quiet
from ppn_jax.config import FIELDS, Config, ConfigError, from_dict, resolve, to_dict
from ppn_jax.errors import WriteFailed
from ppn_jax.rundir import RESUMABLE_FIELDS, RunDirError, describe_os_error

quiet.install()

CHECKPOINT_DIR = "checkpoints"
_abandoned_io = False  # set once a restore or a save here has failed, leaving orbax's other reads or writes behind


def exit_command(code: int) -> NoReturn:
    """End a command with `code`; after a failed restore or save (see `_orbax_io`) without the interpreter's
    shutdown, which would print the abandoned reads' and writes' errors, flushing our own output first."""
    if _abandoned_io:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be used; the message is one sentence for the user."""


def checkpoint_dir(run_dir: str) -> str:
    return os.path.abspath(os.path.join(run_dir, CHECKPOINT_DIR))


def _manager(run_dir: str, keep: int | None, read_only: bool) -> ocp.CheckpointManager:
    options = ocp.CheckpointManagerOptions(
        max_to_keep=keep, enable_async_checkpointing=False, create=not read_only, read_only=read_only
    )
    handlers = {"state": ocp.StandardCheckpointHandler(), "meta": ocp.JsonCheckpointHandler()}
    return ocp.CheckpointManager(checkpoint_dir(run_dir), options=options, item_handlers=handlers)


def describe(config: Config, obs_size: int, action_size: int, iteration: int) -> dict[str, Any]:
    return {"config": to_dict(config), "task": config.task, "obs_size": obs_size, "action_size": action_size,
            "seeds": config.seeds, "iteration": iteration}


_SEP = "__"


def _name(path) -> str:
    parts = []
    for key in path:
        for attr in ("name", "key", "idx"):
            if hasattr(key, attr):
                parts.append(str(getattr(key, attr)))
                break
    return _SEP.join(parts)


def flatten(state) -> dict[str, Any]:
    """{path name: array} without zero-size arrays (orbax cannot save them; MJX data has several)."""
    leaves = jax.tree_util.tree_flatten_with_path(state)[0]
    return {_name(path): leaf for path, leaf in leaves if leaf.size}


def unflatten(flat: dict[str, Any], abstract_state):
    """The inverse of `flatten`, onto the structure of `abstract_state`; zero-size leaves come back as zeros."""
    import jax.numpy as jnp

    paths, treedef = jax.tree_util.tree_flatten_with_path(abstract_state)
    leaves = [flat[_name(path)] if leaf.size else jnp.zeros(leaf.shape, leaf.dtype) for path, leaf in paths]
    return jax.tree_util.tree_unflatten(treedef, leaves)


def nest(flat: dict[str, Any]) -> dict[str, Any]:
    """A flattened state as nested dicts keyed by field names (for reading a checkpoint without its structure)."""
    out: dict[str, Any] = {}
    for name, value in flat.items():
        *parents, leaf = name.split(_SEP)
        node = out
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return out


@contextlib.contextmanager
def _orbax_io() -> Iterator[None]:
    """Around one orbax save or restore. Orbax reads and writes arrays concurrently; when one fails it drops the
    others, whose errors surface later as "exception ignored" tracebacks (dropped coroutines, TensorStore threads
    posting onto a closed event loop, the writer thread's own report), some at the interpreter's shutdown. The
    failure is reported once, as our one-sentence error, so while orbax works its error logs and those leftovers are
    held back, and after a failure they stay held back for good: exit_command then ends the command without the
    shutdown. Nothing here depends on orbax's internals, only on Python's hooks."""
    global _abandoned_io
    absl = logging.getLogger("absl")
    previous = absl.level, sys.unraisablehook, threading.excepthook
    absl.setLevel(logging.CRITICAL)
    sys.unraisablehook = lambda unraisable: None
    threading.excepthook = lambda args: None  # orbax's writer thread: its error reaches us through the save
    try:
        yield
    except BaseException:
        _abandoned_io = True
        raise
    else:
        sys.unraisablehook = previous[1]
        threading.excepthook = previous[2]
    finally:
        absl.setLevel(previous[0])


def checksums(flat: dict[str, Any]) -> dict[str, str]:
    """{name: SHA-256 of the array's dtype, shape and bytes} of a flattened state, as saved beside it."""
    out = {}
    for name, leaf in parallel.to_host(flat).items():  # every process of a multi-process run gets the same
        array = np.ascontiguousarray(leaf)
        digest = hashlib.sha256(f"{array.dtype.str}{array.shape}".encode())
        digest.update(array.tobytes())
        out[name] = digest.hexdigest()
    return out


_TENSORSTORE_OS_ERROR = re.compile(r"os_error_code='(\d+)'")
_TENSORSTORE_FILE = re.compile(r'(?:local file|Failed writing:|Error writing)\s*"([^"]+)"')


def _os_error_in(e: BaseException | None) -> OSError | None:
    """The file system's error behind an exception, if any: an OSError in its chain, or TensorStore's report of one
    (orbax's array writer raises ValueError("... [os_error_code='28']") for a full disk)."""
    seen = set()
    while e is not None and id(e) not in seen:
        if isinstance(e, OSError):
            return e
        code = _TENSORSTORE_OS_ERROR.search(str(e))
        if code:
            files = _TENSORSTORE_FILE.findall(str(e))
            return OSError(int(code[1]), os.strerror(int(code[1])), files[-1] if files else None)
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return None


class Saver:
    """Saves every few iterations, keeping the last `keep` checkpoints, each with the checksums of its arrays."""

    def __init__(self, run_dir: str, keep: int):
        self._run_dir = run_dir
        try:
            self._manager = _manager(run_dir, keep, read_only=False)
        except OSError as e:
            raise RunDirError(f"cannot create the checkpoint folder {describe_os_error(e)}.") from None

    def save(self, iteration: int, state, meta: dict[str, Any]) -> None:
        """Save and wait. RunDirError (one sentence) if the file system refused a write, CheckpointError if orbax
        did not commit the step: either way the run must not say it saved, and older checkpoints stay."""
        flat = flatten(state)
        meta = {**meta, "checksums": checksums(flat)}
        meta[RECORD_CHECKSUM] = record_checksum(meta)
        try:
            with _orbax_io():
                self._manager.save(iteration, args=ocp.args.Composite(
                    state=ocp.args.StandardSave(flat), meta=ocp.args.JsonSave(meta)), force=True)
                self._manager.wait_until_finished()
        except Exception as e:  # orbax raises its own kinds around the file system's errors
            os_error = _os_error_in(e)
            if os_error is None:
                raise
            raise RunDirError(f"could not save checkpoint {iteration} ({describe_os_error(os_error)})") from None
        if not os.path.isdir(os.path.join(checkpoint_dir(self._run_dir), str(iteration))):
            raise CheckpointError(f"checkpoint {iteration} in {checkpoint_dir(self._run_dir)} was not committed; "
                                  "the newest committed checkpoint stays the one to resume from.")

    def close(self) -> None:
        self._manager.close()


def size_bytes(run_dir: str, iteration: int) -> int:
    folder = os.path.join(checkpoint_dir(run_dir), str(iteration))
    return sum(os.path.getsize(os.path.join(d, f)) for d, _, files in os.walk(folder) for f in files)


def saved_iterations(run_dir: str) -> list[int]:
    """Committed checkpoints of a run, oldest first (empty if there are none)."""
    if not os.path.isdir(checkpoint_dir(run_dir)):
        return []
    manager = _manager(run_dir, None, read_only=True)
    try:
        return sorted(manager.all_steps())
    finally:
        manager.close()


def latest_iteration(run_dir: str) -> int:
    steps = saved_iterations(run_dir)
    if not steps:
        raise CheckpointError(f"run directory {run_dir} has no checkpoint to resume from.")
    return steps[-1]


class CheckpointReplaced(CheckpointError):
    """A checkpoint that training rotated away while it was being read."""


def corrupt(run_dir: str, iteration: int, detail: str) -> CheckpointError:
    """The CheckpointError of a damaged checkpoint, offering the previous committed one; a CheckpointReplaced where
    the checkpoint is gone (a running training keeps only its newest ones), which is no damage."""
    folder = os.path.join(checkpoint_dir(run_dir), str(iteration))
    if iteration not in saved_iterations(run_dir):
        return CheckpointReplaced(f"checkpoint {iteration} in {checkpoint_dir(run_dir)} was replaced by a newer one "
                                  f"while it was read (the run keeps only its newest checkpoints); its newest now is "
                                  f"{(saved_iterations(run_dir) or ['none'])[-1]}.")
    earlier = [i for i in saved_iterations(run_dir) if i < iteration]
    offer = (f"the previous checkpoint is {earlier[-1]}: move {folder} out of the way to resume from it"
             if earlier else "there is no earlier checkpoint to resume from")
    return CheckpointError(f"checkpoint {iteration} in {checkpoint_dir(run_dir)} is damaged ({detail}); {offer}.")


def _read(run_dir: str, iteration: int, read):
    """read(manager) on a read-only manager; a damaged checkpoint becomes one CheckpointError sentence."""
    manager = _manager(run_dir, None, read_only=True)
    try:
        with _orbax_io():
            return read(manager)
    except CheckpointError:
        raise
    except Exception as e:  # orbax raises many kinds for damaged files
        detail = f": {str(e).splitlines()[0][:160]}" if str(e) else ""
        raise corrupt(run_dir, iteration, f"{type(e).__name__}{detail}") from None
    finally:
        manager.close()


def verify(run_dir: str, iteration: int, flat: dict[str, Any], meta: dict[str, Any]) -> None:
    """CheckpointError unless every restored array matches the checksum saved with it. A checkpoint saved without
    checksums passes: there is nothing to check it against."""
    saved = meta.get("checksums")
    if saved is None:
        return
    if set(saved) != set(flat):
        missing = sorted(set(saved) ^ set(flat))[0]
        raise corrupt(run_dir, iteration, f"array {missing} is in its checksums or its data, not both")
    for name, digest in checksums(flat).items():
        if digest != saved[name]:
            raise corrupt(run_dir, iteration, f"array {name} does not match its checksum")


RECORD_CHECKSUM = "record_checksum"


def record_checksum(meta: dict[str, Any]) -> str:
    """sha256 of the record's content (every key but the checksum itself), in a canonical JSON form."""
    content = {k: v for k, v in meta.items() if k != RECORD_CHECKSUM}
    return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()


def read_meta(run_dir: str, iteration: int) -> dict[str, Any]:
    """The JSON record saved beside a checkpoint's state, checked against its checksum (a record saved without one
    passes: there is nothing to check it against)."""
    meta = _read(run_dir, iteration,
                 lambda manager: manager.restore(iteration, args=ocp.args.Composite(meta=ocp.args.JsonRestore())).meta)
    if RECORD_CHECKSUM in meta and record_checksum(meta) != meta[RECORD_CHECKSUM]:
        raise corrupt(run_dir, iteration, "its record (config, sizes, step counts) does not match its checksum")
    return meta


def check_compatible(meta: dict[str, Any], config: Config, run_dir: str, obs_size: int | None = None,
                     action_size: int | None = None) -> None:
    """Refuse a checkpoint made for another task or seed count, or (where given) observation or action size: the
    first two are known before the task's environment is built, so a wrong resume is refused without building it."""
    for name, want in (("task", config.task), ("seeds", config.seeds), ("obs_size", obs_size),
                       ("action_size", action_size)):
        if want is not None and meta.get(name) != want:
            raise CheckpointError(
                f"the checkpoint in {run_dir} was made with {name}={meta.get(name)!r}, but this run has "
                f"{name}={want!r}."
            )
    # The checkpoint's own record, not config.yaml (which a hand edit may have changed), says what was trained.
    saved = resolve(from_dict({k: v for k, v in meta.get("config", {}).items() if k in FIELDS}))
    config = resolve(config)
    for name in FIELDS:
        if name in RESUMABLE_FIELDS or name in ("run_dir", "run_name") or getattr(saved, name) == getattr(config, name):
            continue
        raise CheckpointError(
            f"{name}={getattr(config, name)!r} differs from {getattr(saved, name)!r}, the value the checkpoint in "
            f"{run_dir} was trained with; a resume may change only {', '.join(RESUMABLE_FIELDS)}.")


def restore_flat(run_dir: str, iteration: int) -> dict[str, Any]:
    """A checkpoint's state as saved ({path name: array}, see `flatten`) on this process's first device, whatever
    devices it was saved from, without knowing its structure."""
    device = jax.sharding.SingleDeviceSharding(jax.local_devices()[0])

    def read(manager):
        saved = manager.item_metadata(iteration)["state"]
        target = {name: jax.ShapeDtypeStruct(m.shape, m.dtype, sharding=device) for name, m in saved.items()}
        return manager.restore(iteration, args=ocp.args.Composite(state=ocp.args.StandardRestore(target))).state

    flat = _read(run_dir, iteration, read)
    verify(run_dir, iteration, flat, read_meta(run_dir, iteration))
    return flat


def restore_state(run_dir: str, iteration: int, abstract_state):
    """The state of a checkpoint, in the structure of `abstract_state` (from jax.eval_shape). Reads only."""

    def read(manager):
        saved = set(manager.item_metadata(iteration)["state"])
        wanted = flatten(abstract_state)
        if set(wanted) != saved:
            name = sorted(set(wanted) ^ saved)[0]
            raise CheckpointError(f"checkpoint {iteration} in {run_dir} holds another training state than this "
                                  f"version of ppn_jax trains ({name} is in one, not the other).")
        return manager.restore(iteration, args=ocp.args.Composite(state=ocp.args.StandardRestore(wanted))).state

    flat = _read(run_dir, iteration, read)
    verify(run_dir, iteration, flat, read_meta(run_dir, iteration))
    state = unflatten(flat, abstract_state)
    for a, b in zip(jax.tree.leaves(state), jax.tree.leaves(abstract_state), strict=True):
        if a.shape != b.shape or a.dtype != b.dtype:
            raise CheckpointError(f"checkpoint {iteration} in {run_dir} does not match this run's shapes.")
    return state


def check_resumes(configs: list[Config], resume_dirs: list[str | None]) -> None:
    """CheckpointError for a resume whose newest checkpoint has no readable record or was made for another task
    or seed count; found before the task's environment is built (tens of seconds for a large MJX task on a CPU)."""
    for config, resume_dir in zip(configs, resume_dirs, strict=True):
        if resume_dir is not None:
            iteration = latest_iteration(resume_dir)
            check_compatible(read_meta(resume_dir, iteration), config, resume_dir)


def check_length(config: Config, run_dir: str, iteration: int) -> None:
    """ConfigError for a resume whose total_steps the saved run has already reached or passed."""
    if iteration < config.num_iterations:
        return
    if iteration == config.num_iterations:
        raise ConfigError(f"{run_dir} has finished its {iteration} iterations; to train it further, resume with a "
                          f"larger --total_steps (now {config.total_steps}).")
    raise ConfigError(f"total_steps={config.total_steps} ({config.num_iterations} iterations) is not accepted for "
                      f"{run_dir}, whose newest checkpoint is iteration {iteration}; a resume cannot shorten a run.")


def write_failed(error: Exception, run_dirs: list[str]) -> WriteFailed:
    """WriteFailed for a refused write during training, naming each run's last good checkpoint."""
    what = str(error).rstrip(".") if isinstance(error, RunDirError) else (
        f"could not write {describe_os_error(error)}")
    kept = []
    for run_dir in run_dirs:
        try:
            steps = saved_iterations(run_dir)
        except Exception:  # a directory that cannot be read cannot name its checkpoints either
            steps = []
        kept.append(f"{run_dir}: iteration {steps[-1]}" if steps else f"{run_dir}: none")
    return WriteFailed(f"{what}; training stopped. Last good checkpoint: {'; '.join(kept)}.")

