"""The CPU hang that ppn_jax/__init__.py's XLA flag avoids: two independent Cholesky calls on batches of 1280
matrices (as MJX's solver makes for 20 agents x 64 envs) hang on a 2-core CPU under XLA's concurrency-optimised
scheduler. Run in a subprocess, because the flag must be set before JAX starts its CPU backend."""

import subprocess
import sys
import textwrap

PROGRAM = textwrap.dedent("""
    {setup}
    import os
    assert "--xla_cpu_enable_concurrency_optimized_scheduler=false" in os.environ["XLA_FLAGS"]
    import jax
    import jax.numpy as jnp

    def step(_, x):
        return 0.5 * x + 0.5 * jnp.linalg.cholesky(x + 0.01 * jnp.eye(9)) @ jnp.linalg.cholesky(x).mT

    a = jax.random.normal(jax.random.PRNGKey(0), (1280, 9, 9))
    x = jax.jit(lambda x: jax.lax.fori_loop(0, 50, step, x))(a @ a.mT + 9.0 * jnp.eye(9))
    assert bool(jnp.isfinite(x).all())
    """)


def test_concurrent_batched_cholesky_finishes_after_importing_ppn_jax():
    program = PROGRAM.format(setup="import ppn_jax  # noqa: F401  (sets the scheduler flag)")
    subprocess.run([sys.executable, "-c", program], timeout=120, check=True, env={"PATH": "", "JAX_PLATFORMS": "cpu"})
