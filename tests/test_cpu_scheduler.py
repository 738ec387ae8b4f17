"""The CPU hang that the XLA flag of `ppn_jax.process.prepare_process` avoids: two independent Cholesky calls on
batches of 1280 matrices (as MJX's solver makes for 20 agents x 64 envs) hang on a 2-core CPU under XLA's
concurrency-optimised scheduler. Run in a subprocess, because the flag must be set before JAX starts its CPU backend."""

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


def test_concurrent_batched_cholesky_finishes_after_prepare_process():
    program = PROGRAM.format(setup="import ppn_jax; ppn_jax.prepare_process()")
    subprocess.run([sys.executable, "-c", program], timeout=120, check=True, env={"PATH": "", "JAX_PLATFORMS": "cpu"})


def test_importing_ppn_jax_changes_no_environment_variable():
    program = textwrap.dedent("""
        import os
        import jax, mujoco, brax, orbax.checkpoint  # noqa: F401, E401  (jax sets two variables of its own)
        before = dict(os.environ)
        import ppn_jax, ppn_jax.cli, ppn_jax.runner, ppn_jax.sweep, ppn_jax.evaluate  # noqa: F401, E401
        assert dict(os.environ) == before, set(os.environ.items()) ^ set(before.items())
        ppn_jax.make_train  # noqa: B018  (the lazy API loads without setting anything either)
        assert dict(os.environ) == before
        """)
    subprocess.run([sys.executable, "-c", program], timeout=120, check=True, env={"PATH": "", "JAX_PLATFORMS": "cpu"})
