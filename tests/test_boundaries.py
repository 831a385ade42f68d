"""Walls and absorbing layers against their exact reflections (docs/boundaries.md).

- A rigid wall is the mirror image: a run with a wall equals, particle by
  particle, a run without walls on the doubled domain whose initial field
  holds the image pulse (1D and a 2D corner, fixed and moving particles).
- The reflected pulse keeps its sign at a rigid end and flips it at a soft
  one; its error against the image solution is the free pulse's.
- A closed pipe's resonances are ``n c0 / (2L)`` shifted by exactly the
  scheme's phase-speed error at ``k = n π / L`` (the dispersion analysis).
- The absorbing layer reflects at most 0.1% of the energy at every
  wavenumber of the band with a layer one wavelength thick; what it reflects
  is the rigid wall's echo behind it, ``exp(-4 a / (q + 1))``; its profile is
  differentiable (gradient against finite differences) and optimised.
"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxsph as js
from jaxsph import metrics, reflection
from jaxsph.absorbing import layer_depth
from jaxsph.analytic import images, theory_pressure
from jaxsph.scene import Absorber, RadialPulse, Scene
from jaxsph.solver import default_params, make_run

from test_effects import _has


def _pulse_scene(**kw):
    base = dict(name="t", dx=0.05, h=0.1, kernel="cubic", courant=0.1, error_P=50.0, moving=False)
    base.update(kw)
    return Scene(**base)


@pytest.mark.parametrize("moving", [False, True])
def test_a_rigid_wall_is_its_mirror_image_1d(moving):
    T = 8.0 / 340
    wall = _pulse_scene(domain=(0.0, 20.0), walls=(("rigid", "open"),), end_time=T, moving=moving,
                        radial_pulses=(RadialPulse((5.0,), 0.5, 50.0),))
    free = _pulse_scene(domain=(-20.0, 20.0), end_time=T, moving=moving,
                        radial_pulses=(RadialPulse((5.0,), 0.5, 50.0), RadialPulse((-5.0,), 0.5, 50.0)))
    a, b = js.simulate(wall), js.simulate(free)
    xa, xb = np.asarray(a.final.x[:, 0]), np.asarray(b.final.x[:, 0])
    sel = np.nonzero(np.asarray(js.make_lattice(free).x0[:, 0]) >= -1e-9)[0][: len(xa)]
    np.testing.assert_allclose(np.asarray(a.final.p), np.asarray(b.final.p)[sel], rtol=0, atol=1e-10 * 50)
    np.testing.assert_allclose(xa, xb[sel], rtol=0, atol=1e-12)
    assert abs(float(a.final.u[0, 0])) < 1e-12  # u . n = 0 on the wall
    # the wall really reflects: without it the left half would have left through an open end
    assert float(np.max(np.asarray(a.final.p)[(xa > 2) & (xa < 4)])) > 20.0


@pytest.mark.slow
def test_a_rigid_corner_is_its_three_images_2d():
    T = 2.0 / 340
    c = (1.5, 2.0)
    kw = dict(dx=0.1, h=0.2, end_time=T)
    wall = _pulse_scene(domain=((0.0, 7.0), (0.0, 7.0)), walls=(("rigid", "open"), ("rigid", "open")),
                        radial_pulses=(RadialPulse(c, 0.5, 50.0),), **kw)
    imgs = [RadialPulse((sx * c[0], sy * c[1]), 0.5, 50.0) for sx in (1, -1) for sy in (1, -1)]
    free = _pulse_scene(domain=((-7.0, 7.0), (-7.0, 7.0)), radial_pulses=tuple(imgs), **kw)
    assert len(images(wall, wall.radial_pulses[0])) == 4  # the pulse and three images
    a, b = js.simulate(wall), js.simulate(free)
    x0 = np.asarray(js.make_lattice(free).x0)
    keep = np.nonzero((x0[:, 0] >= -1e-9) & (x0[:, 1] >= -1e-9))[0]
    np.testing.assert_allclose(np.asarray(a.final.p), np.asarray(b.final.p)[keep], rtol=0, atol=1e-10 * 50)


def _sign_near(res, x_lo, x_hi):
    x = np.asarray(res.final.x[:, 0])
    p = np.asarray(res.final.p)[(x > x_lo) & (x < x_hi)]
    return p[np.argmax(np.abs(p))]


def test_rigid_keeps_and_soft_flips_the_sign_with_the_free_pulses_error():
    free = _pulse_scene(domain=(-6.0, 26.0), end_time=8.0 / 340, radial_pulses=(RadialPulse((10.0,), 0.5, 50.0),))
    e_free = metrics.evaluate(free, js.simulate(free))
    for preset, sign in ((js.rigid_end, 1), (js.soft_end, -1)):
        sc = preset()
        res = js.simulate(sc)
        peak = _sign_near(res, 2.0, 4.0)  # the reflected half, back at x = 3 m
        assert sign * peak > 20.0, (sc.name, peak)
        e = metrics.evaluate(sc, res)
        # the same pulse, the same run length: the reflection adds no error of its own
        assert 0.9 < e["l2_rel"] / e_free["l2_rel"] < 1.1, (sc.name, e["l2_rel"], e_free["l2_rel"])
        assert 0.9 < e["linf"] / e_free["linf"] < 1.1
        # without the wall's images the error is that of a pulse missing half of itself
        th_free = np.asarray(theory_pressure(free.replace(radial_pulses=(RadialPulse((5.0,), 0.5, 50.0),),
                                                          domain=(-16.0, 26.0)), res.final.x[:, 0], res.t))
        assert np.max(np.abs(np.asarray(res.final.p) - th_free)) > 20.0


def test_soft_wall_holds_the_pressure_at_zero():
    sc = js.soft_end()
    res = js.simulate(sc)
    assert abs(float(res.final.p[0])) < 1e-9 * 50
    assert float(np.max(np.abs(np.asarray(res.final.p)))) > 20


def test_a_closed_pipe_is_a_periodic_ring_of_twice_its_length():
    T = 4 * 10.0 / 340  # two round trips
    sc = js.pipe(end_time=T, sensors=())
    ring = sc.replace(domain=(-10.0, 10.0), periodic=True, walls=(),
                      radial_pulses=(RadialPulse((2.3,), 0.25, 1.0), RadialPulse((-2.3,), 0.25, 1.0)))
    a, b = js.simulate(sc), js.simulate(ring)
    x0 = np.asarray(js.make_lattice(ring).x0[:, 0])
    keep = np.concatenate([np.nonzero(x0 >= -1e-9)[0], [0]])  # the pipe's x = 10 m is the ring's -10 m
    np.testing.assert_allclose(np.asarray(a.final.p), np.asarray(b.final.p)[keep], rtol=0, atol=1e-10)
    # and both follow their image theories (the walls' reflections, the ring's periods) equally well
    ea, eb = metrics.evaluate(sc, a), metrics.evaluate(ring, b)
    assert abs(ea["l2_rel"] / eb["l2_rel"] - 1) < 0.02, (ea["l2_rel"], eb["l2_rel"])


def test_pipe_resonances_are_the_schemes_phase_speed():
    sc = js.pipe()
    res = js.simulate(sc)
    modes = metrics.pipe_resonances(sc, res, 12)
    for m in modes:
        assert abs(m["f_theory"] - m["n"] * 340.0 / 20.0) < 1e-12
        # the resonances are n c0 / 2L to the scheme's phase-speed error, and that error is the analysis'
        assert abs(m["error"] - m["predicted_error"]) < 5e-5, m
    assert abs(modes[0]["error"]) < 3e-4 and abs(modes[-1]["error"]) < 0.025
    # the dispersion is what moves them: the 12th mode is 2% low, far beyond the reading error
    assert modes[-1]["error"] < -0.02
    # over 20 round trips the energy in the pipe stays put (the wall particles count half)
    x0 = js.make_lattice(sc).x0
    w = metrics.wall_weights(sc, x0)
    assert w[0] == 0.5 and w[-1] == 0.5 and np.all(w[1:-1] == 1)
    p0, u0 = js.analytic.initial_fields(sc, x0)
    e0 = float(metrics.acoustic_energy(p0, u0, sc, w))
    e1 = float(metrics.acoustic_energy(res.final.p, res.final.u, sc, w))
    assert abs(e1 / e0 - 1) < 5e-3, e1 / e0


def test_absorber_reflects_under_a_thousandth_over_the_band():
    sc = js.PRESETS["absorber"]()
    D = sc.absorber.thickness
    kc = 0.5 * reflection.band(sc)
    assert abs(D - 2 * np.pi / kc) < 0.05 * D  # one wavelength at the band's centre
    res = js.simulate(sc)
    e = metrics.evaluate(sc, res)
    assert e["reflected_energy"] < 1e-3 and e["l2_rel"] is None
    k, R = reflection.reflection_spectrum(sc, res)
    assert k.max() > 5.0 and np.all(R < 1e-3), R.max()
    # what comes back is the rigid wall's echo, attenuated on the way in and out
    echo = np.exp(-4 * sc.absorber.strength / (sc.absorber.order + 1))
    assert 0.5 < e["reflected_energy"] / echo < 2.0
    # a layer of strength 0 is a rigid wall: everything comes back
    none = js.simulate(sc.replace(absorber=Absorber(D, 0.0, 2)))
    assert float(metrics.reflected_energy(sc, none)) > 0.95


@pytest.mark.slow
def test_absorber_profile_gradient_matches_finite_differences_and_optimises():
    sc = js.PRESETS["absorber"](absorber=Absorber(0.6, 6.0, 2), end_time=23.6 / 340, domain=(8.0, 32.0))
    run = jax.jit(make_run(sc))
    p0 = default_params(sc)

    def loss(a):
        return jnp.log(metrics.reflected_energy(sc, run(p0._replace(absorber=a))))

    a0 = p0.absorber
    g = np.asarray(jax.jit(jax.grad(loss))(a0))
    eps = 1e-5
    for q in range(4):
        d = jnp.zeros(4).at[q].set(eps)
        fd = (float(loss(a0 + d)) - float(loss(a0 - d))) / (2 * eps)
        assert abs(g[q] - fd) < 1e-6 * max(1.0, abs(fd)), (q, g[q], fd)
    fit = reflection.optimise_absorber(sc, iterations=4, learning_rate=0.5)
    assert fit.coefficients.shape == (5, 4) and fit.reflected[-1] < 0.7 * fit.reflected[0]


@pytest.mark.slow
def test_room_converges_to_the_image_sources():
    """The room's field against the sum of its image sources: second order as
    Δx halves at h = 2 Δx (a missing or misplaced image would leave a floor)."""
    sc = js.room2d()
    assert len(images(sc, sc.radial_pulses[0])) > 8  # every wall, and the corners, reflect by the end
    e = [metrics.evaluate(s, js.simulate(s))["rms"] for s in (sc.replace(dx=0.1, h=0.2), sc)]
    order = metrics.fitted_order([0.1, 0.05], e)
    assert 1.6 < order < 2.3, (e, order)
    assert e[1] / 50 < 0.03


@pytest.mark.slow
def test_absorbing_layers_on_four_sides_in_2d():
    sc = Scene(name="box", domain=((0.0, 10.0), (0.0, 10.0)), walls=(("absorbing",) * 2,) * 2,
               absorber=Absorber(2.4, 10.0, 2), dx=0.1, h=0.2, end_time=7.4 / 340,
               radial_pulses=(RadialPulse((5.0, 5.0), 0.5, 50.0),), error_P=50.0, moving=False)
    res = js.simulate(sc)
    r = float(metrics.reflected_energy(sc, res))
    assert r < 1e-3, r
    # the same box with rigid walls keeps its energy inside
    rigid = js.simulate(sc.replace(walls=(("rigid",) * 2,) * 2, absorber=None))
    x0 = js.make_lattice(sc).x0
    out = layer_depth(sc, x0) == 0
    kept = float(metrics.acoustic_energy(rigid.final.p[out], rigid.final.u[out], sc))
    e0 = float(metrics.acoustic_energy(*js.analytic.initial_fields(sc, x0[out]), sc))
    assert kept / e0 > 0.05


def test_walls_and_layers_only_where_declared():
    sc = js.rigid_end(end_time=0.002)
    assert _has(sc, "walls") and not _has(sc, "absorber")
    open_ = js.rigid_end(end_time=0.002, walls=())
    assert not _has(open_, "walls")
    ab = js.PRESETS["absorber"](end_time=0.002)
    assert _has(ab, "absorber") and "absorber" in js.effect_names(ab)


@pytest.mark.parametrize("change, field", [
    (dict(walls=(("rigid", "open"),), periodic=True, domain=(0.0, 20.0)), "walls[0]"),
    (dict(walls=(("rigid", "open"),), pair_path="general"), "walls"),
    (dict(walls=(("wall", "open"),)), "walls[0][0]"),
    (dict(walls=(("rigid", "open"),), domain=(0.01, 20.0)), "domain[0][0]"),
    (dict(walls=(("absorbing", "open"),)), "absorber"),
    (dict(absorber=Absorber(1.0, 5.0)), "absorber"),
    (dict(walls=(("absorbing", "absorbing"),), absorber=Absorber(9.9, 5.0)), "absorber.thickness"),
    (dict(walls=(("rigid", "open"), ("rigid", "open"))), "walls"),
])
def test_bad_boundaries_name_their_field(change, field):
    base = dict(domain=(0.0, 20.0), end_time=0.001, radial_pulses=(RadialPulse((10.0,), 0.5, 50.0),))
    base.update(change)
    with pytest.raises(ValueError) as e:
        _pulse_scene(**base)
    assert str(e.value).startswith(field + ":"), str(e.value)


def test_absorber_fields_refuse_bad_values():
    for kw, field in ((dict(thickness=-1.0, strength=1.0), "absorber.thickness"),
                      (dict(thickness=1.0, strength=-1.0), "absorber.strength"),
                      (dict(thickness=1.0, strength=1.0, order=5), "absorber.order")):
        with pytest.raises(ValueError, match=field):
            Absorber(**kw)


def test_boundaries_from_toml(tmp_path):
    f = tmp_path / "pipe.toml"
    f.write_text('preset = "absorber"\nwalls = [["absorbing", "rigid"]]\nend_time = 0.001\n'
                 '[absorber]\nthickness = 1.2\nstrength = 8.0\norder = 3\n')
    sc = js.load_scene(f)
    assert sc.faces == (("absorbing", "rigid"),) and sc.absorber == Absorber(1.2, 8.0, 3)
    assert sc.mirrors == ((1, 1),)


# ---------------------------------------------------------------- CSPM and jitter
def test_cspm_restores_the_lattice_accuracy_on_jittered_particles_at_a_wall():
    """Jittered particles (0.1 and 0.2 dx) triple and sextuple the reflected
    pulse's error; with CSPM it is back at the lattice's (within 5%)."""
    lattice = metrics.evaluate(js.rigid_end(), js.simulate(js.rigid_end()))["l2_rel"]
    for j, factor in ((0.1, 2.5), (0.2, 5.0)):
        e = {kc: metrics.evaluate(sc, js.simulate(sc))["l2_rel"]
             for kc, sc in ((kc, js.rigid_end(jitter=j, kernel_correction=kc)) for kc in ("off", "cspm"))}
        assert e["off"] > 2.5 * lattice
        assert e["off"] / e["cspm"] > factor, (j, e)
        assert abs(e["cspm"] / lattice - 1) < 0.05, (j, e, lattice)


def test_jitter_is_seeded_bounded_and_keeps_wall_particles_on_the_wall():
    from jaxsph.pairs import jitter_displacement

    sc = js.rigid_end(jitter=0.2, jitter_seed=3)
    a, b = jitter_displacement(sc), jitter_displacement(sc)
    np.testing.assert_array_equal(a, b)
    assert 0.15 * sc.dx < np.max(np.abs(a)) <= 0.2 * sc.dx and a[0, 0] == 0.0
    assert not np.array_equal(a, jitter_displacement(sc.replace(jitter_seed=4)))
    res = js.simulate(sc)
    np.testing.assert_allclose(np.asarray(res.final.x), js.make_lattice(sc).x0 + a, atol=1e-12)  # fixed: stay put
    with pytest.raises(ValueError, match="^jitter:"):
        js.simulate(js.room2d(jitter=0.1))  # 2D cubic h = 2 dx: skin 0.12 dx allows at most 0.043


@pytest.mark.slow
def test_cspm_removes_the_long_wave_phase_error_of_the_2d_lattice():
    """On the 2D lattice the cubic kernel at h = 2 dx has a first moment
    M = -sum V r_x dW/dx != 1: a floor of -9e-4 in the phase speed; CSPM
    divides the pair sums by M, so the mode's frequency moves by exactly that."""
    from jaxsph.analysis import lattice_offsets

    sc0 = js.mode2d(snapshots=tuple(np.linspace(0.0, js.mode2d().end_time, 9)))
    l = lattice_offsets("cubic", 2.0, 2) * sc0.dx
    r = np.linalg.norm(l, axis=1)
    kern = sc0.kernel_obj
    M = -float(np.sum(sc0.dx**2 * l[:, 0] * np.asarray(kern.F(r, sc0.h, 2)) * l[:, 0]))
    assert abs(M - 1) > 5e-4
    err = {kc: metrics.mode_phase_speed_error(s, js.simulate(s)) for kc, s in
           (("off", sc0), ("cspm", sc0.replace(kernel_correction="cspm")))}
    assert abs((1 + err["cspm"]) - (1 + err["off"]) / M) < 2e-5, (err, M)  # both sums divided by M


def test_cspm_only_where_declared():
    sc = js.rigid_end(end_time=0.002)
    assert not _has(sc, "kernel_correction")
    assert _has(sc.replace(kernel_correction="cspm"), "kernel_correction")
    assert _has(sc.replace(kernel_correction="cspm", moving=True), "kernel_correction")


def test_the_toml_examples_of_the_boundaries_page_run(tmp_path):
    import re
    from pathlib import Path

    page = (Path(__file__).parent.parent / "docs" / "boundaries.md").read_text()
    blocks = re.findall(r"```toml\n(.*?)```", page, re.S)
    assert len(blocks) == 2
    for q, body in enumerate(blocks):
        f = tmp_path / f"b{q}.toml"
        f.write_text(body)
        sc = js.load_scene(f)
        assert sc.walls and (sc.absorber is not None) == (q == 1)
        res = js.simulate(sc.replace(end_time=0.002, sensors=()))
        assert np.isfinite(np.asarray(res.final.p)).all()


@pytest.mark.slow
def test_a_rigid_and_soft_corner_is_its_images_in_3d():
    """3D: rigid walls at the low faces of axes 0 and 1 and a soft one on axis 2
    equal the free run with the seven images (signs by the soft face)."""
    T = 0.1 / 340
    c = (0.4, 0.5, 0.6)
    kw = dict(dx=0.1, h=0.15, end_time=T, courant=0.1)
    wall = _pulse_scene(domain=((0.0, 2.2),) * 3, walls=(("rigid", "open"), ("rigid", "open"), ("soft", "open")),
                        radial_pulses=(RadialPulse(c, 0.2, 50.0),), **kw)
    imgs = [RadialPulse((sx * c[0], sy * c[1], sz * c[2]), 0.2, 50.0 * (1 if sz > 0 else -1))
            for sx in (1, -1) for sy in (1, -1) for sz in (1, -1)]
    free = _pulse_scene(domain=((-2.2, 2.2),) * 3, radial_pulses=tuple(imgs), **kw)
    assert len(images(wall, wall.radial_pulses[0])) == 8
    a, b = js.simulate(wall), js.simulate(free)
    x0 = np.asarray(js.make_lattice(free).x0)
    keep = np.nonzero(np.all(x0 >= -1e-9, axis=1))[0]
    # soft: equal up to the p/rho^2 nonlinearity, which the free run's odd images do not share
    # (delta rho / rho0 = 4e-4 at 50 Pa: measured 7e-5 Pa on the soft face, 1.4e-6 of P)
    np.testing.assert_allclose(np.asarray(a.final.p), np.asarray(b.final.p)[keep], rtol=0, atol=1e-5 * 50)


def _room3d_error(dx):
    sc = js.room3d(dx=dx, h=2 * dx)
    return metrics.evaluate(sc, js.simulate(sc))["l2_rel"]


def test_a_rooms_images_are_one_loop_in_the_program():
    # room3d's pulse has over 200 images: summed in the program as one loop over their table (its
    # compile 10 s -> 1 s here), not one exp per image; the sum is the unrolled one's
    from jaxsph import analytic
    from jaxsph.solver.api import compiled

    sc = js.room3d(dx=0.2, h=0.4)
    n_images = len(images(sc, sc.radial_pulses[0]))
    assert n_images > 20 * analytic.IMAGES_UNROLLED
    text = compiled(sc).fn.lower(js.default_params(sc)).as_text()
    assert text.count("stablehlo.exponential") < 10, text.count("stablehlo.exponential")
    x = jnp.asarray(js.make_lattice(sc).x0)
    looped = analytic.initial_fields(sc, x)[0]
    unrolled = sum(rp.amplitude * jnp.exp(-jnp.sum((x - jnp.asarray(rp.center)) ** 2, axis=1) / (2 * rp.sigma**2))
                   for rp, _ in images(sc, sc.radial_pulses[0]))
    np.testing.assert_allclose(np.asarray(looped), np.asarray(unrolled), rtol=0, atol=1e-12 * sc.radial_pulses[0].amplitude)


def test_room3d_at_its_coarsest_spacing_follows_the_image_sources():
    """The shoebox room at Δx = 0.2 m (8736 particles, 128 offsets as a loop): the field after
    the wave met all six walls against the sum of its images (measured 0.515 relative L2)."""
    sc = js.room3d(dx=0.2, h=0.4)
    assert len(images(sc, sc.radial_pulses[0])) > 26  # the six walls, their edges and corners reflect
    assert 0.3 < _room3d_error(0.2) < 0.6


@pytest.mark.slow
def test_room3d_converges_to_the_image_sources_at_second_order():
    # three spacings a 2-core machine affords (walls on lattice sites: dx = 1/k m); measured
    # 0.515, 0.376, 0.284 (fitted order 1.77)
    dxs = [1 / 5, 1 / 6, 1 / 7]
    e = [_room3d_error(dx) for dx in dxs]
    order = metrics.fitted_order(dxs, e)
    assert 1.6 < order < 2.3, (e, order)
