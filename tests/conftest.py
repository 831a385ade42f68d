import os
import shutil
import tempfile

# XLA:CPU's loop emitters instead of its fusion emitters, for the tests only: they compile the
# same programs in 0.55-0.75 of the time (docs/performance.md, "The suite's own time"), and
# compiling is most of a test's time; the numbers are the default pipeline's to 1e-20, which
# tests/test_suite_flags.py checks against a fresh process with XLA's defaults.
# JAXSPH_TEST_XLA_DEFAULT=1 runs the suite with XLA's defaults.
SUITE_XLA_FLAG = "--xla_cpu_use_fusion_emitters=false"
if os.environ.get("JAXSPH_TEST_XLA_DEFAULT") != "1" and SUITE_XLA_FLAG not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + SUITE_XLA_FLAG).strip()



def roundoff_tol(n_steps: int, dtype: str = "float64", margin: float = 4.0) -> float:
    """The relative difference two programs of the same run may show when they are not the same
    program on the same machine (another process's pipeline, another instruction set, another
    device count): each step rounds once in a different order, and a stable linear run carries
    those errors on without growth, so at most ``n_steps`` roundings of ``eps`` each, times a margin.
    Within one process and machine the same program is bit for bit, and tests say so exactly."""
    import numpy as np

    return margin * n_steps * float(np.finfo(dtype).eps)


def without_suite_flag(flags: str) -> str:
    """``flags`` (an ``XLA_FLAGS`` value) without :data:`SUITE_XLA_FLAG`: XLA's default pipeline."""
    return flags.replace(SUITE_XLA_FLAG, "").strip()


import jax  # noqa: E402  (after XLA_FLAGS: read when the backend starts)

jax.config.update("jax_enable_x64", True)

# One persistent compilation cache for the whole test run, shared by the xdist
# workers and the subprocesses the tests start (they inherit the variable): a
# program that several tests compile is compiled once.  The controller makes
# the folder and removes it at the end; JAX keys each entry on the program
# itself, so a stale entry can never be read for another program.
_CACHE_ENV = "JAXSPH_TEST_COMPILATION_CACHE"
if _CACHE_ENV not in os.environ:
    os.environ[_CACHE_ENV] = tempfile.mkdtemp(prefix="jaxsph-test-cache-")
    _OWNER = True
else:
    _OWNER = False
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", os.environ[_CACHE_ENV])
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.5")
jax.config.update("jax_compilation_cache_dir", os.environ[_CACHE_ENV])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


def pytest_unconfigure(config):
    if _OWNER and not hasattr(config, "workerinput"):
        shutil.rmtree(os.environ[_CACHE_ENV], ignore_errors=True)
