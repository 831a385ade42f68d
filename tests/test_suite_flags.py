"""The suite compiles with XLA:CPU's loop emitters (``conftest.SUITE_XLA_FLAG``)
because they compile faster; what every other test asserts holds for XLA's
default pipeline only if both give the same numbers.  Here they do: runs in
1D (fixed and moving particles) and 2D, a sensor's record and a forward-mode
value and gradient, computed in this process and in a fresh one with XLA's
defaults, agree to the round-off their steps allow (``conftest.roundoff_tol``:
two pipelines order a step's sums differently; measured here: bit for bit,
but for one gradient component 1e-20 apart)."""
import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from conftest import SUITE_XLA_FLAG, roundoff_tol, without_suite_flag

CODE = textwrap.dedent('''
    import json
    import jax
    jax.config.update("jax_enable_x64", True)
    import numpy as np
    import jaxsph as js

    out = {}
    cases = {"propagation fixed": js.propagation(end_time=0.01, moving=False, sensors=(5.0,)),
             "propagation moving": js.propagation(end_time=0.01, moving=True),
             "pulse2d": js.pulse2d(end_time=0.2 / 340, alpha=0.1, beta=0.5)}
    for name, sc in cases.items():
        r = js.simulate(sc)
        out[name] = [np.asarray(r.final.p).ravel().tolist(), np.asarray(r.final.u).ravel().tolist()]
        if sc.sensors:
            out[name].append(np.asarray(r.records["sensors"]).ravel().tolist())
    v, g = js.value_and_grad(cases["propagation moving"], 0.03, 0.5)
    out["gradient"] = [[float(v)], np.asarray(g).ravel().tolist()]
    out["n_steps"] = [[max(sc.n_steps for sc in cases.values())]]
    print(json.dumps(out))
''')


def _here():
    ns = {}
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        exec(CODE, ns)
    return json.loads(buf.getvalue().strip().splitlines()[-1])


@pytest.mark.slow
def test_the_suites_compile_flag_changes_no_number():
    assert SUITE_XLA_FLAG in os.environ.get("XLA_FLAGS", "") or os.environ.get("JAXSPH_TEST_XLA_DEFAULT") == "1"
    env = dict(os.environ, XLA_FLAGS=without_suite_flag(os.environ.get("XLA_FLAGS", "")))
    res = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, env=env, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    default = json.loads(res.stdout.strip().splitlines()[-1])
    here = _here()
    assert set(default) == set(here)
    tol = roundoff_tol(int(default.pop("n_steps")[0][0]))
    here.pop("n_steps")
    for name in default:
        for a, b in zip(here[name], default[name]):
            a, b = np.asarray(a), np.asarray(b)
            assert a.shape == b.shape and a.size > 0
            scale = max(float(np.max(np.abs(b))), 1e-300)
            assert float(np.max(np.abs(a - b))) <= tol * scale, name


def test_the_library_compiles_with_one_explicit_pipeline_and_nests_inside_a_users_jit(monkeypatch):
    """jaxsph's programs are made by solver.tuning.jit with the compiler options of the pipeline in
    force (tuning.PIPELINE, or JAXSPH_XLA_PIPELINE); JAX takes options only on a top-level jit, so
    inside a user's jax.jit the plain program is traced: the same numbers either way."""
    import jax
    import pytest

    import jaxsph as js
    from jaxsph.solver import tuning

    assert tuning.compiler_options("cpu") == tuning.PIPELINES["cpu"][tuning.PIPELINE["cpu"]]
    monkeypatch.setenv("JAXSPH_XLA_PIPELINE", "loop")
    assert tuning.compiler_options("cpu") == {"xla_cpu_use_fusion_emitters": False}
    sc = js.pulse(end_time=0.0021, moving=False, alpha=0.1)  # a scene no other test compiles
    from jaxsph.solver import compiled, default_params

    program = compiled(sc).fn  # made by tuning.jit under the loop pipeline (read when a program is first made)
    params = default_params(sc)
    top = np.asarray(program(params).final.p)
    nested = jax.jit(lambda p: program(p).final.p)(params)  # compiler options on a nested jit would raise
    np.testing.assert_allclose(np.asarray(nested), top, rtol=0, atol=roundoff_tol(sc.n_steps) * np.abs(top).max())
    monkeypatch.setenv("JAXSPH_XLA_PIPELINE", "fast")
    with pytest.raises(ValueError, match="JAXSPH_XLA_PIPELINE"):
        tuning.compiler_options("cpu")
    assert tuning.compiler_options("gpu") == {}


def test_3d_runs_compile_with_the_loop_emitters_and_give_the_defaults_numbers():
    """The one per-scene pipeline device (Tuning.pipeline): 3D runs compile with XLA:CPU's loop
    emitters (2.5-3.3x faster per step, scripts/pipelines.py), 1D and 2D with XLA's defaults; the
    3D numbers are the default pipeline's to round-off, in this process."""
    import jaxsph as js
    from jaxsph.solver import compiled, default_params, default_tuning

    assert default_tuning(js.propagation()).pipeline is None and default_tuning(js.pulse2d()).pipeline is None
    sc = js.pulse3d(dx=0.2, h=0.3, end_time=0.0004, alpha=0.1)
    t = default_tuning(sc)
    assert t.pipeline == "loop"
    p = default_params(sc)
    loop = np.asarray(compiled(sc, tuning=t).fn(p).final.p)
    default = np.asarray(compiled(sc, tuning=t.replace(pipeline="default")).fn(p).final.p)
    np.testing.assert_allclose(loop, default, rtol=0, atol=roundoff_tol(sc.n_steps) * np.abs(default).max())
