"""One persistent XLA compilation cache for the whole test session, this process and the commands it starts.

Many tests run the same small programs again (the toy task's training chunk through a dozen `train.py`
subprocesses, an MJX task's reset and step); each compiles once and later processes load it. The cache is a fresh
folder per session, removed at its end, so no test sees another session's programs.
"""

import atexit
import os
import shutil
import tempfile

if "JAX_COMPILATION_CACHE_DIR" not in os.environ:  # set before jax is imported; subprocesses inherit it
    _cache = tempfile.mkdtemp(prefix="ppn_jax_tests_xla_cache_")
    atexit.register(shutil.rmtree, _cache, ignore_errors=True)
    os.environ.update(JAX_COMPILATION_CACHE_DIR=_cache, JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0",
                      JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES="0")
