"""Process-wide settings that JAX and MuJoCo read once, when they start: `prepare_process` sets them (where the user has
not), and the commands, `make_train` and `load_agents` call it first, so that importing ppn_jax changes nothing.

- jaxlib 0.10's CPU LAPACK kernels (the Cholesky of MJX's constraint solver) split a large batch of matrices over
  XLA's intra-op thread pool and wait for it from a thread of that pool. XLA's concurrency-optimised scheduler can
  start as many such calls at once as the pool has threads, and then every thread waits forever (a deadlock that
  tests/test_cpu_scheduler.py reproduces). The flag only changes CPU compilation, and only takes effect if set
  before JAX starts its CPU backend.
- MuJoCo picks its GL backend when first imported; headless machines (servers, Colab) need EGL, a GPU's or Mesa's.
"""

from __future__ import annotations

import os

CPU_SCHEDULER_FLAG = "--xla_cpu_enable_concurrency_optimized_scheduler"


def prepare_process() -> None:
    """Turn off XLA's concurrency-optimised CPU scheduler and pick EGL for MuJoCo's renderer, unless set already. In
    a script of your own that uses JAX or MuJoCo before ppn_jax does, call it first."""
    if CPU_SCHEDULER_FLAG not in os.environ.get("XLA_FLAGS", ""):
        os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {CPU_SCHEDULER_FLAG}=false".strip()
    os.environ.setdefault("MUJOCO_GL", "egl")
