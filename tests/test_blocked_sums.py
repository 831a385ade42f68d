"""2D/3D pair sums in blocks of the lattice that stay in cache (``Tuning.block_sites``,
docs/performance.md): every ordered offset of a block before the next gives the
whole-lattice loop's numbers to 1e-12 — fixed and moving particles, walls, CSPM,
an absorbing layer, jitter, sensors, a forward-mode gradient, several devices —
and the program's size depends neither on the lattice nor on the kernel's reach."""
import subprocess
import sys
import textwrap
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxsph as js
from jaxsph.scene import Absorber, RadialPulse, Scene
from jaxsph.solver.api import _params, compiled
from jaxsph.solver.backends import Grid
from jaxsph.solver.tuning import default_tuning

WHOLE = dict(unrolled_offsets=False, block_sites=None)
# 300 sites: several blocks a plane in 3D and a last block that reaches past the box
BLOCKS = dict(unrolled_offsets=False, block_sites=300)

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # the 3D preset's box grows to hold the wave
    CASES = {
        "2D pulse, fixed, viscous, sensors": js.pulse2d(dx=0.1, h=0.3, end_time=0.0005, alpha=0.1, beta=0.5,
                                                       sensors=((0.3, 0.2), (-0.5, 0.1))),
        "2D room, rigid walls, moving": js.room2d(dx=0.1, end_time=0.0005, moving=True, alpha=0.1, beta=0.5),
        "2D periodic mode, moving, CSPM": js.mode2d(end_time=0.0005, moving=True, kernel_correction="cspm"),
        "2D pulse, jitter": js.pulse2d(dx=0.1, h=0.2, end_time=0.0005, jitter=0.03),
        "2D absorbing box": Scene(name="box", domain=((0.0, 3.0), (0.0, 3.0)), walls=(("absorbing",) * 2,) * 2,
                                  absorber=Absorber(0.6, 10.0, 2), dx=0.1, h=0.2, end_time=0.001,
                                  radial_pulses=(RadialPulse((1.5, 1.5), 0.3, 50.0),), error_P=50.0),
        "3D pulse, moving, viscous": js.pulse3d(dx=0.2, h=0.25, end_time=0.0003, moving=True, alpha=0.1, beta=0.5),
    }


def _run(sc, **tuning):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return js.simulate(sc, tuning=default_tuning(sc).replace(**tuning))


def _close(a, b):
    a, b = np.asarray(a), np.asarray(b)
    scale = max(float(np.abs(b).max()), 1e-300)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * scale)


# two cases in the default suite, the rest with the slow tests
FAST = ("2D pulse, fixed, viscous, sensors", "3D pulse, moving, viscous")


@pytest.mark.parametrize("name", [n if n in FAST else pytest.param(n, marks=pytest.mark.slow) for n in CASES])
def test_blocks_give_the_whole_lattice_numbers(name):
    sc = CASES[name]
    ref, blk = _run(sc, **WHOLE), _run(sc, **BLOCKS)
    assert float(np.abs(np.asarray(ref.final.p)).max()) > 0 and np.isfinite(np.asarray(blk.final.p)).all()
    _close(blk.final.p, ref.final.p)
    _close(blk.final.u, ref.final.u)
    if sc.moving:
        _close(blk.final.x, ref.final.x)
    if sc.sensors:
        _close(blk.records["sensors"], ref.records["sensors"])
    assert int(blk.first_bad_step) == int(ref.first_bad_step)


def test_fixed_particles_meet_their_gradients_in_one_product_per_block():
    # the blocked momentum sum of fixed particles is the coefficient rows' product with the
    # gradient table (Grid.fold_rows): its numbers are the one-kernel fold's
    sc = CASES["2D pulse, fixed, viscous, sensors"]
    pairs = js.make_model(sc).pairs
    B = Grid(pairs, block_sites=300)
    rng = np.random.default_rng(1)
    f = B.pad(jnp.asarray(rng.standard_normal(pairs.n)))
    table = jnp.asarray(rng.standard_normal((len(B.groups), 2)))

    def row(grp):
        a, b = B.pick(grp, f)
        return a * b - b

    rows = B.fold_rows(row, table)
    one = B.fold(lambda grp, acc: acc + row(grp)[None] * table[B.group_of(grp)][:, None], jnp.zeros((2, B.frame)))
    assert rows.shape == (2, B.span)
    np.testing.assert_allclose(np.asarray(rows), np.asarray(one), rtol=0, atol=1e-12 * float(np.abs(one).max()))


def test_the_blocks_cover_the_lattice_with_every_ordered_offset():
    sc = CASES["3D pulse, moving, viscous"]
    pairs = js.make_model(sc).pairs
    whole, cut = Grid(pairs), Grid(pairs, block_sites=300)
    assert cut.frame == 300 and cut.blocks * 300 >= cut.span > (cut.blocks - 1) * 300
    assert len(cut.groups) == 2 * len(whole.groups)  # each unordered offset and its reverse
    assert sorted(cut.ks) == sorted(whole.ks + [-k for k in whole.ks])
    one = Grid(pairs, block_sites=10**9)  # longer than the lattice: one block
    assert one.blocks == 1 and one.frame == one.span


@pytest.mark.parametrize("moving", [False, True], ids=["fixed: coefficient rows", "moving"])
def test_a_forward_mode_gradient_through_the_blocks(moving):
    sc = js.mode2d(end_time=0.0005, alpha=0.1, beta=0.5, moving=moving)
    p0 = js.default_params(sc)
    out = {}
    for name, kw in (("whole", WHOLE), ("blocks", BLOCKS)):
        run = js.make_run(sc, tuning=default_tuning(sc).replace(**kw))
        out[name] = jax.jvp(lambda a: jnp.sum(run(p0._replace(alpha=a)).final.p ** 2), (p0.alpha,),
                            (jnp.ones(()),))
    assert abs(float(out["whole"][1])) > 0
    np.testing.assert_allclose(float(out["blocks"][0]), float(out["whole"][0]), rtol=1e-12)
    np.testing.assert_allclose(float(out["blocks"][1]), float(out["whole"][1]), rtol=1e-10)


def _hlo_lines(sc, **tuning):
    t = default_tuning(sc).replace(**tuning)
    c = compiled(sc, None, t, False)
    return len(c.fn.lower(_params(sc, None, None, None, None)).as_text().splitlines())


def test_the_blocked_program_grows_neither_with_the_lattice_nor_the_reach():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scenes = [js.pulse3d(dx=dx, h=q * dx, end_time=0.0002, alpha=0.1, beta=0.5)
                  for dx, q in ((0.2, 1.25), (0.1, 1.25), (0.2, 2.5))]
    n = [js.make_model(s).lattice.n for s in scenes]
    offs = [len(js.make_model(s).pairs.offsets) for s in scenes]
    assert n[1] > 4 * n[0] and offs[2] > 6 * offs[0], (n, offs)
    lines = [_hlo_lines(s, **BLOCKS) for s in scenes]
    assert max(lines) <= 1.05 * min(lines), lines


SHARDED = textwrap.dedent('''
    import os
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=2").strip()
    import jax, numpy as np
    jax.config.update("jax_enable_x64", True)
    import jaxsph as js
    from jaxsph.solver.tuning import default_tuning
    worst = 0.0
    for sc in (js.pulse2d(end_time=0.3 / 340, alpha=0.1, beta=0.5, domain=((-6.0, 5.9), (-6.0, 6.0)), moving=True),
               js.pulse3d(end_time=0.1 / 340, alpha=0.1, beta=0.5, domain=((-2.2, 2.1),) + ((-2.2, 2.2),) * 2)):
        t = default_tuning(sc)
        ref = js.simulate(sc, tuning=t.replace(unrolled_offsets=False, block_sites=None))
        r = js.simulate(sc, devices=2, tuning=t.replace(unrolled_offsets=False, block_sites=300))
        for a, b in ((r.final.p, ref.final.p), (r.final.u, ref.final.u)):
            s = float(np.max(np.abs(np.asarray(b))))
            assert s > 0
            worst = max(worst, float(np.max(np.abs(np.asarray(a) - np.asarray(b)))) / s)
    print(worst)
''')


@pytest.mark.slow
def test_blocks_on_each_devices_slab_give_the_one_device_numbers():
    out = subprocess.run([sys.executable, "-c", SHARDED], capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    assert float(out.stdout.split()[-1]) < 1e-12, out.stdout


def test_the_default_sums_in_blocks_only_where_they_were_measured_to_pay():
    """default_tuning: 3D sums its offsets as the loop at every reach (1.0-1.7x faster a step than
    unrolled at 16-40 offsets), in blocks with fixed particles (pulse3d 2.4x a step,
    scripts/blocked_sums.py); the whole-lattice loop in 2D (0.86-1.08x there) and with moving
    particles; 2D unrolls its offsets where they are few. The memory and cost models take the
    same path (offsets_as_loop)."""
    from jaxsph.advise.predict import _looped
    from jaxsph.advise.search import Candidate
    from jaxsph.scene.fields import offsets_as_loop
    from jaxsph.solver.tuning import BLOCK_SITES

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fixed3d = js.pulse3d(dx=0.2, h=0.3, end_time=0.0003)
        few3d = js.pulse3d(dx=0.2, h=0.22, end_time=0.0003)
        chosen = {
            "3D fixed, 61 offsets": default_tuning(fixed3d),
            "3D fixed, 16 offsets": default_tuning(few3d),
            "3D moving": default_tuning(fixed3d.replace(moving=True)),
            "3D jitter": default_tuning(fixed3d.replace(jitter=0.01)),
            "2D fixed, h = 3 dx": default_tuning(js.pulse2d(dx=0.1, h=0.3, end_time=0.0005)),
            "2D fixed, h = 2 dx": default_tuning(js.pulse2d(dx=0.1, h=0.2, end_time=0.0005)),
        }
    assert len(js.make_model(few3d).pairs.offsets) == 16
    for name in ("3D fixed, 61 offsets", "3D fixed, 16 offsets"):
        assert chosen[name].block_sites == BLOCK_SITES and not chosen[name].unrolled_offsets, name
    assert not chosen["3D moving"].unrolled_offsets
    for sc in (few3d, fixed3d, js.pulse2d(dx=0.1, h=0.3), js.pulse2d(dx=0.1, h=0.2)):
        looped = not default_tuning(sc).unrolled_offsets
        assert offsets_as_loop(sc.dim, len(js.make_model(sc).pairs.offsets)) == looped
        assert _looped(Candidate(sc.dx, round(sc.h / sc.dx, 9), "cubic", "liu", 0.04, False, "float64"), sc.dim) == looped
    for name in ("3D moving", "3D jitter", "2D fixed, h = 3 dx", "2D fixed, h = 2 dx"):
        assert chosen[name].block_sites is None, name
    assert chosen["2D fixed, h = 2 dx"].unrolled_offsets and not chosen["2D fixed, h = 3 dx"].unrolled_offsets
