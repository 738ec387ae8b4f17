"""One run over several processes (hosts): joining `jax.distributed`, and what the processes must agree on.

A process learns its place from, in this order: the command's `--coordinator HOST:PORT --num_processes N
--process_id I`; the environment's `JAX_COORDINATOR_ADDRESS`, `JAX_NUM_PROCESSES` and `JAX_PROCESS_ID` (what
`python -m ppn_jax.launch` sets); or a cluster JAX detects by itself (SLURM with more than one task, Open MPI,
...). Without any of them the run is one process and nothing here does anything.

After `start`, `jax.devices()` lists every process's devices and the layouts of `parallel.py` span them all. Every
process runs the same program on its share; process 0 alone writes the run directory's files and prints progress,
and the checkpoints are written by all of them together (orbax's multi-process path). On the CPU the processes'
collectives go through gloo. `placement` reads no more than the arguments and the environment, so the command
checks them before JAX loads.
"""

from __future__ import annotations

import os
import signal
import sys
from typing import NamedTuple

import numpy as np

ENV_ADDRESS, ENV_COUNT, ENV_ID = "JAX_COORDINATOR_ADDRESS", "JAX_NUM_PROCESSES", "JAX_PROCESS_ID"
# A process that stops answering the coordinator is declared dead after this long, and every other process then
# ends with an error instead of waiting in a collective forever.
HEARTBEAT_TIMEOUT_S = 30
_MAX_TEXT = 4096


class Placement(NamedTuple):
    """Where this process sits (all None: JAX detects the cluster by itself)."""

    coordinator_address: str | None
    num_processes: int | None
    process_id: int | None


def placement(coordinator: str | None = None, num_processes: int | None = None,
              process_id: int | None = None) -> Placement | None:
    """This process's placement from the arguments, else the environment; None for a one-process run.
    ValueError with one sentence for an incomplete or inconsistent one."""
    coordinator = coordinator or os.environ.get(ENV_ADDRESS)
    if num_processes is None and os.environ.get(ENV_COUNT):
        num_processes = _whole(ENV_COUNT, os.environ[ENV_COUNT])
    if process_id is None and os.environ.get(ENV_ID):
        process_id = _whole(ENV_ID, os.environ[ENV_ID])
    given = [v is not None for v in (coordinator, num_processes, process_id)]
    if any(given) and not all(given):
        raise ValueError("a multi-process run needs all three of the coordinator address, the number of processes "
                         f"and this process's id (--coordinator, --num_processes, --process_id or {ENV_ADDRESS}, "
                         f"{ENV_COUNT}, {ENV_ID}).")
    if all(given):
        if num_processes < 1 or not 0 <= process_id < num_processes:
            raise ValueError(f"process id {process_id} is not accepted with {num_processes} processes; it must lie "
                             f"in [0, {num_processes - 1}].")
        return None if num_processes == 1 else Placement(coordinator, num_processes, process_id)
    if int(os.environ.get("SLURM_NTASKS", "1")) > 1 or int(os.environ.get("OMPI_COMM_WORLD_SIZE", "1")) > 1:
        return Placement(None, None, None)
    return None


def _whole(name: str, value: str) -> int:
    try:
        return int(value)
    except ValueError:
        raise ValueError(f"{name}={value!r} is not accepted; expected a whole number.") from None


def start(where: Placement | None, timeout_s: int = 300) -> None:
    """Join the multi-process run `where` describes (before anything else touches JAX's devices); nothing for None.
    The coordinator waits `timeout_s` for every process to arrive."""
    if where is None:
        return
    import jax

    jax.config.update("jax_cpu_collectives_implementation", "gloo")  # only the CPU backend reads it
    jax.distributed.initialize(**where._asdict(), initialization_timeout=timeout_s,
                               heartbeat_timeout_seconds=HEARTBEAT_TIMEOUT_S)


def is_multiprocess() -> bool:
    """Whether this run spans several processes."""
    import jax

    return jax.process_count() > 1


def is_primary() -> bool:
    """Whether this process writes the run's files and prints (process 0, or the only one)."""
    import jax

    return jax.process_index() == 0


def say(message: str) -> None:
    """A line of the run's log on stderr (process 0 alone speaks for a multi-process run)."""
    if is_primary():
        print(message, file=sys.stderr)


def broadcast_text(text: str) -> str:
    """Process 0's `text` on every process (each passes its own; only process 0's counts)."""
    import jax

    if jax.process_count() == 1:
        return text
    from jax.experimental import multihost_utils

    data = text.encode()[:_MAX_TEXT]
    buffer = np.zeros(_MAX_TEXT + 4, np.uint8)
    buffer[:4] = np.frombuffer(np.uint32(len(data)).tobytes(), np.uint8)
    buffer[4:4 + len(data)] = np.frombuffer(data, np.uint8)
    shared = np.asarray(multihost_utils.broadcast_one_to_all(buffer))
    length = int(np.frombuffer(shared[:4].tobytes(), np.uint32)[0])
    return shared[4:4 + length].tobytes().decode()


def any_process(flag: bool) -> bool:
    """Whether `flag` holds on any process (all agree on the answer): a stop that one process saw, say."""
    import jax

    if jax.process_count() == 1:
        return flag
    from jax.experimental import multihost_utils

    return bool(np.any(multihost_utils.process_allgather(np.array([flag]))))


def lost_peer(error: BaseException) -> str | None:
    """The sentence for a runtime error of a multi-process run's collectives (a process died or stopped
    answering), None for any other error."""
    import jax

    if jax.process_count() == 1 or not isinstance(error, jax.errors.JaxRuntimeError):
        return None
    first_line = str(error).splitlines()[0] if str(error) else type(error).__name__
    return (f"process {jax.process_index()} lost another process of this multi-process run ({first_line}); resume "
            "the run from its last checkpoint with --resume.")


def barrier(name: str) -> None:
    """Wait until every process has reached the barrier `name`."""
    import jax

    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        multihost_utils.sync_global_devices(name)


class StopOnSignal:
    """Turns SIGINT and SIGTERM into a flag that the chunk loop reads between chunks."""

    def __init__(self):
        self.signal_name: str | None = None

    def __enter__(self):
        self._previous = {s: signal.signal(s, self._handle) for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def _handle(self, signum, _frame):
        self.signal_name = signal.Signals(signum).name
        say(f"\n{self.signal_name} received: finishing the current chunk, then saving.")

    def __exit__(self, *exc):
        for s, handler in self._previous.items():
            signal.signal(s, handler)

    def agreed(self) -> bool:
        """Whether the run stops here, one answer for every process: a signal that reaches one process only, or
        reaches it after the others have asked, stops them all at the same iteration (their collectives and saves
        would otherwise wait for each other)."""
        if any_process(bool(self.signal_name)):
            self.signal_name = self.signal_name or "another process's stop"
            return True
        return False
