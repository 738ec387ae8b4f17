"""Runs a ppn_jax command with the final evaluation's compile, which a start runs on a thread while the chunks
train, done on the main thread instead, right after the first chunk is dispatched (the device trains that chunk
meanwhile). `bench/paper_run.py --in_turn` times a start this way beside the usual one: what the thread saves.

Usage:  python bench/in_turn.py train.py [train.py's options]
"""

from __future__ import annotations

import concurrent.futures
import os
import runpy
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from ppn_jax import runner  # noqa: E402


class InTurn(concurrent.futures.Executor):
    """An executor that runs each task as it is submitted, on the submitting thread."""

    def __init__(self, *args, **kwargs):
        pass

    def submit(self, fn, /, *args, **kwargs) -> concurrent.futures.Future:
        future: concurrent.futures.Future = concurrent.futures.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as e:  # handed to the caller through the Future, as a thread's would be
            future.set_exception(e)
        return future


if __name__ == "__main__":
    runner.ThreadPoolExecutor = InTurn
    sys.argv = sys.argv[1:]
    runpy.run_path(sys.argv[0], run_name="__main__")
