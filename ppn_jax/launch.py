"""Start one run as several local processes: `python -m ppn_jax.launch --processes N [--devices_per_process K] --
train.py ARGS...`.

Each process gets the coordinator's address (a free port on 127.0.0.1), the process count and its id through
JAX's environment variables (see `distributed.py`), and with `--devices_per_process` that many forced CPU devices,
so a multi-process run can be tried on one machine; on several hosts, start `train.py` on each with `--coordinator
--num_processes --process_id` (or under SLURM, which JAX reads by itself). Ctrl-C or SIGTERM goes to every process
(they checkpoint together). When one process fails, the others are killed (their collectives would wait for it
forever) and the launcher exits with its code; the run resumes from its last checkpoint.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import time

from ppn_jax.distributed import ENV_ADDRESS, ENV_COUNT, ENV_ID
from ppn_jax.errors import CommandParser
from ppn_jax.process import prepare_process


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def process_env(base: dict, address: str, count: int, process_id: int, devices: int | None) -> dict:
    env = {**base, ENV_ADDRESS: address, ENV_COUNT: str(count), ENV_ID: str(process_id)}
    if devices:
        env["XLA_FLAGS"] = f"{base.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count={devices}".strip()
        env["JAX_PLATFORMS"] = "cpu"
    return env


def _stop(processes: list[subprocess.Popen], sig: int) -> None:
    for p in processes:
        if p.poll() is None:
            p.send_signal(sig)


def main(argv: list[str] | None = None) -> int:
    prepare_process()  # the processes it starts inherit the settings
    parser = CommandParser(prog="python -m ppn_jax.launch", description=__doc__.split("\n\n")[0])
    parser.add_argument("--processes", type=int, required=True, help="how many processes to start")
    parser.add_argument("--devices_per_process", type=int, default=None,
                        help="force this many CPU devices in each process (for trying the layouts without GPUs)")
    parser.add_argument("--port", type=int, default=None, help="the coordinator's port (default: a free one)")
    parser.add_argument("command", nargs=argparse.REMAINDER, help="-- then the command: train.py ARGS, or ppn-train")
    args = parser.parse_args(argv)
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if args.processes < 1 or (args.devices_per_process is not None and args.devices_per_process < 1) or not command:
        print("error: --processes and --devices_per_process must be at least 1, and a command must follow '--'.",
              file=sys.stderr)
        return 2
    if command[0].endswith(".py"):
        command = [sys.executable, *command]
    address = f"127.0.0.1:{args.port or free_port()}"
    processes = [subprocess.Popen(command, env=process_env(dict(os.environ), address, args.processes, i,
                                                           args.devices_per_process),
                                  stdout=None if i == 0 else subprocess.DEVNULL)
                 for i in range(args.processes)]
    forward = lambda signum, _frame: _stop(processes, signum)  # noqa: E731
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, forward)
    first_failure = None
    while first_failure is None:
        running = [p.poll() for p in processes].count(None)  # polls every process (any() would stop at the first)
        failed = [(i, p.returncode) for i, p in enumerate(processes) if p.returncode not in (None, 0)]
        if failed:
            # A process killed by a signal is the cause, and one that then exited 1 for its lost peer the effect;
            # the effect can be seen first while the killed process is still being torn down, so look again.
            time.sleep(2.0)
            failed = [(i, p.returncode) for i, p in enumerate(processes) if p.poll() not in (None, 0)]
            first_failure = min(failed, key=lambda failure: failure[1] >= 0)
            print(f"error: process {first_failure[0]} of {args.processes} exited with code {first_failure[1]}; "
                  "stopping the others (the run resumes from its last checkpoint).", file=sys.stderr)
            _stop(processes, signal.SIGKILL)  # their collectives wait for the lost process: they cannot save
            for p in processes:
                p.wait()
        elif not running:
            first_failure = (0, 0)
        else:
            time.sleep(0.2)
    code = first_failure[1]
    return code if code >= 0 else 1  # killed by a signal


def entry() -> None:
    sys.exit(main())


if __name__ == "__main__":
    entry()
