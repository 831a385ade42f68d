"""The lattice offsets as one loop inside the program (``Tuning(unrolled_offsets=False)``)
give the unrolled program's numbers, and the program no longer grows with
the kernel's reach."""
import re
import warnings

import jax
import numpy as np
import pytest

import jaxsph as js
from jaxsph.solver.api import _params, compiled
from jaxsph.solver.tuning import UNROLL_MAX_OFFSETS, default_tuning

LOOP = dict(unrolled_offsets=False, block_sites=None)  # the loop over the whole lattice
UNROLLED = dict(unrolled_offsets=True)


def _final(sc, **tuning):
    t = default_tuning(sc).replace(**tuning)
    r = js.simulate(sc, tuning=t)
    return np.asarray(r.final.p), np.asarray(r.final.u)


with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # the 3D preset's box grows to hold the wave at h = 0.3 m
    CASES = {
        "1D moving, viscous, symplectic": js.propagation(end_time=0.004, moving=True, integrator="symplectic",
                                                         alpha=0.1, beta=0.5),
        "1D rigid end, CSPM, jitter": js.rigid_end(end_time=0.002, jitter=0.05, kernel_correction="cspm"),
        "1D absorber": js.PRESETS["absorber"](end_time=0.002),
        # h = 3 dx: 56 offsets, past the unrolling limit (the default loops them)
        "2D pulse, fixed, viscous": js.pulse2d(dx=0.1, h=0.3, end_time=0.0005, alpha=0.1, beta=0.5),
        # h = 2 dx: 24 offsets (the unrolled moving program compiles in a third of h = 3 dx's time)
        "2D pulse, moving": js.pulse2d(dx=0.1, h=0.2, end_time=0.0005, moving=True),
        "2D periodic mode, moving, CSPM": js.mode2d(end_time=0.0005, moving=True, kernel_correction="cspm"),
        "2D room, rigid walls, moving": js.room2d(dx=0.1, end_time=0.0005, moving=True),
        # h = 1.25 dx: 33 offsets (the loop's body is the same at any count; the unrolled compile is not)
        "3D pulse, moving, viscous": js.pulse3d(dx=0.2, h=0.25, end_time=0.0003, moving=True, alpha=0.1, beta=0.5),
    }


@pytest.mark.parametrize("name", list(CASES))
def test_the_loop_equals_the_unrolled_offsets(name):
    sc = CASES[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        (p0, u0), (p1, u1) = _final(sc, **UNROLLED), _final(sc, **LOOP)
    scale = np.abs(p0).max()
    assert scale > 0 and np.isfinite(p1).all()
    np.testing.assert_allclose(p1, p0, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(u1, u0, rtol=0, atol=1e-12 * max(np.abs(u0).max(), 1e-300))


def _hlo_lines(sc, **tuning):
    t = default_tuning(sc).replace(**tuning)
    c = compiled(sc, None, t, False)
    return len(c.fn.lower(_params(sc, None, None, None, None)).as_text().splitlines())


def test_the_looped_program_does_not_grow_with_the_reach():
    # 2D pulse at h = 1.5 dx (14 offsets) and 3.25 dx (68): the looped program is the same
    # size (only its tables' constants differ); the unrolled one grows with the offsets
    small, large = (js.pulse2d(dx=0.1, h=q * 0.1, end_time=0.0004, alpha=0.1, beta=0.5) for q in (1.5, 3.25))
    n = [len(js.make_model(s).pairs.offsets) for s in (small, large)]
    assert n[1] > 4 * n[0]
    loop = [_hlo_lines(s, **LOOP) for s in (small, large)]
    unrolled = [_hlo_lines(s, **UNROLLED) for s in (small, large)]
    assert loop[1] <= 1.05 * loop[0], loop
    assert unrolled[1] > 2.5 * unrolled[0], unrolled
    c = compiled(large, None, default_tuning(large).replace(**LOOP), False)
    assert re.search(r"stablehlo.while", c.fn.lower(_params(large, None, None, None, None)).as_text())


def test_default_tuning_loops_past_the_offset_limit():
    few = js.pulse2d(dx=0.1, h=0.15)
    many = js.pulse2d(dx=0.1, h=0.325)
    assert len(js.make_model(few).pairs.offsets) <= UNROLL_MAX_OFFSETS < len(js.make_model(many).pairs.offsets)
    assert default_tuning(few).unrolled_offsets and not default_tuning(many).unrolled_offsets
    assert default_tuning(js.propagation()).unrolled_offsets  # 1D: unrolled (x5-6 per step)


@pytest.mark.slow
def test_forward_gradient_through_the_loop_equals_the_unrolled():
    from jaxsph.gradients import make_loss

    # h = 1.5 dx (14 offsets): the unrolled jvp compiles in about half the time of h = 2 dx's 24
    sc = js.pulse2d(dx=0.1, h=0.15, end_time=0.0006, moving=True, viscosity="monaghan", alpha=0.1, beta=0.5)
    vals = []
    for t in (UNROLLED, LOOP):
        loss = make_loss(sc, tuning=default_tuning(sc).replace(**t))
        vals.append(jax.jit(lambda a: jax.jvp(lambda z: loss(z, 0.5), (a,), (1.0,)))(0.1))
    assert vals[0][1] != 0
    np.testing.assert_allclose(np.array(vals[1]), np.array(vals[0]), rtol=1e-11)


def test_default_tuning_is_plain_off_the_measured_platform():
    # every device was measured on XLA:CPU; a GPU gets the equations as written, the offsets a loop
    for sc in (js.propagation(), js.pulse2d(), js.pulse3d()):
        assert default_tuning(sc, platform="gpu") == js.Tuning.plain()
        assert default_tuning(sc, platform="cpu") != js.Tuning.plain()
    assert not js.Tuning.plain().unrolled_offsets


def test_gpu_check_reports_the_device_and_every_part(tmp_path):
    # with no time at all, the report still names the device and says that no part ran
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "scripts" / "gpu_check.py"
    r = subprocess.run([sys.executable, str(script), "--budget", "0", "--quiet", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    md = (tmp_path / "gpu_check.md").read_text()
    assert "Device: " in md and "(cpu), jax " in md
    assert md.count("Not run: the budget of 0 s was spent.") == 5


def test_the_program_does_not_grow_with_the_particles():
    # no per-particle constant is folded into the program (the sites and the open faces'
    # indicator are built in it): 8x the particles, the same lowered program but for its shapes
    def text(n):
        half = n * 0.1 / 2
        sc = js.pulse3d(dx=0.1, h=0.15, domain=((-half, half - 0.1),) * 3, end_time=0.0001)
        c = compiled(sc, None, default_tuning(sc), False)
        return c.fn.lower(_params(sc, None, None, None, None)).as_text()

    small, large = text(40), text(80)
    assert len(large) < 1.05 * len(small), (len(small), len(large))
    assert len(large) < 2e5  # 80^3 sites x 3 float64 would be 12 MB of literal
