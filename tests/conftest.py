"""One persistent XLA compilation cache for the whole test session, this process and the commands it starts; quick
compiler settings; the slowest test files first, so that pytest-xdist's two workers finish together; and a
fixture that records which programs JAX compiles.

Many tests run the same small programs again (the toy task's training chunk through a dozen `train.py`
subprocesses, an MJX task's reset and step); each compiles once and later processes load it. The cache is a fresh
folder per session, removed at its end, so no test sees another session's programs. pytest-xdist's workers
inherit the folder from the controller process, which loads this file first.

Most tests' programs run for a second or less, and XLA's CPU compiler spends several seconds optimising each, so
the session compiles at LLVM's lowest optimisation level and without XLA's MLIR fusion emitters
(`PPN_JAX_TEST_XLA_FLAGS`; set it empty for XLA's defaults): a two-iteration training chunk of the toy task
(PPN d=2, 2 seeds of 16 envs, 32 steps, 4 minibatches) then compiles in 4.3 s instead of 14.1 on a 2-core CPU
(jax 0.10.2) and runs in 2.3 s instead of 0.6, and the whole suite gains more on compiling than it loses on
running. Neither setting changes a result beyond float rounding.
"""

import atexit
import contextlib
import logging
import os
import shutil
import tempfile

import pytest

from ppn_jax.process import prepare_process

if "JAX_COMPILATION_CACHE_DIR" not in os.environ:  # set before jax is imported; subprocesses inherit it
    _cache = tempfile.mkdtemp(prefix="ppn_jax_tests_xla_cache_")
    atexit.register(shutil.rmtree, _cache, ignore_errors=True)
    # A size limit makes jax lock the folder around each read and write (filelock), so the test workers that
    # pytest-xdist starts never read an entry another one is still writing.
    os.environ.update(JAX_COMPILATION_CACHE_DIR=_cache, JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0",
                      JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES="0", JAX_COMPILATION_CACHE_MAX_SIZE=str(16 << 30),
                      # two workers on one GPU must not each take 75% of its memory up front
                      XLA_PYTHON_CLIENT_PREALLOCATE="false")
prepare_process()  # as the commands do, before anything starts JAX or imports mujoco
QUICK_COMPILE = os.environ.setdefault("PPN_JAX_TEST_XLA_FLAGS",
                                     "--xla_backend_optimization_level=0 --xla_cpu_use_fusion_emitters=false")
if QUICK_COMPILE not in os.environ.get("XLA_FLAGS", ""):  # the controller; workers and subprocesses inherit it
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {QUICK_COMPILE}".strip()

# Minutes each on a 2-core CPU (MJX compiles, subprocesses); the rest take seconds. pytest-xdist hands out files
# in collection order (`--no-loadscope-reorder`), so these go first and the short ones fill the gaps at the end.
SLOW_FILES = ("test_gym_tasks.py", "test_multiprocess.py", "test_checkpoint.py", "test_bench.py", "test_trainer.py",
              "test_command.py", "test_parallel.py", "test_losses.py", "test_tasks.py", "test_faults.py",
              "test_notebooks.py", "test_envs.py")


@pytest.fixture
def compiled_programs():
    """A context manager that records the names of the programs JAX compiles within it ("Compiling jit(NAME) ..."
    of `jax.log_compiles`) into the list it yields."""
    import jax

    @contextlib.contextmanager
    def record():
        names = []

        class Record(logging.Filter):
            def filter(self, record):
                message = record.getMessage()
                if message.startswith("Compiling "):
                    names.append(message.split("(", 1)[1].split(")", 1)[0])
                return False  # recorded, not printed

        logger, quiet = logging.getLogger("jax._src.interpreters.pxla"), Record()
        logger.addFilter(quiet)
        dispatch = logging.getLogger("jax._src.dispatch")
        level = dispatch.level
        dispatch.setLevel(logging.ERROR)  # its "Finished tracing ..." lines, also on under log_compiles
        try:
            with jax.log_compiles(True):
                yield names
        finally:
            logger.removeFilter(quiet)
            dispatch.setLevel(level)

    return record


# The full tier (`-m full`, which .ci/run runs after the default tier): the files whose tests start subprocesses,
# run the notebooks or the README's lines, compare MJX with Gymnasium step by step, or start several processes;
# minutes each on 2 cores. A test elsewhere that starts processes, or trains or compiles for half a minute or more
# on 2 cores, is marked `full` itself.
FULL_FILES = ("test_gym_tasks.py", "test_multiprocess.py", "test_notebooks.py", "test_bench.py", "test_checkpoint.py",
              "test_command.py", "test_cpu_scheduler.py", "test_parallel.py", "test_gym_resets.py", "test_readme.py")


def pytest_collection_modifyitems(items):
    for item in items:
        if item.path.name in FULL_FILES:
            item.add_marker(pytest.mark.full)
    rank = {name: k for k, name in enumerate(SLOW_FILES)}
    items.sort(key=lambda item: rank.get(item.path.name, len(SLOW_FILES)))  # stable: each file keeps its order
