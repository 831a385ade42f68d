"""Sound in 2D and 3D (docs/physics.md §8): the theory, the lattice fast path
against the general pair path, and the checks that prove the d-dimensional code."""
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import integrate, special

import jaxsph as js
from jaxsph.analytic import radial_pulse_pressure, theory_pressure
from jaxsph.metrics import evaluate, fitted_order
from jaxsph.scene import RadialPulse, Scene, Source, StandingMode
from jaxsph.solver import make_model


def _hankel_quad(A, sigma, c0, r, t):
    """The 2D pulse by adaptive quadrature (scipy's QUADPACK), a second rule beside Gauss-Legendre."""
    f = lambda k: np.exp(-0.5 * (k * sigma) ** 2) * np.cos(c0 * k * t) * special.j0(k * r) * k  # noqa: E731
    val, _ = integrate.quad(f, 0.0, 12.0 / sigma, limit=2000, epsabs=1e-14, epsrel=1e-13)
    return A * sigma**2 * val


def test_2d_pulse_theory_agrees_with_a_second_quadrature_to_1e_10():
    rp = RadialPulse((0.0, 0.0), 1.0, 50.0)
    r = np.array([0.0, 0.3, 1.0, 2.05, 3.0, 4.7, 6.5, 9.9])
    for t in (0.0, 0.004, 3.0 / 340.0):
        mine = np.asarray(radial_pulse_pressure(rp, 2, jnp.asarray(r), t, 340.0, 11.0, 3.0 / 340.0))
        ref = np.array([_hankel_quad(50.0, 1.0, 340.0, ri, t) for ri in r])
        np.testing.assert_allclose(mine, ref, rtol=0, atol=1e-10 * 50.0)
    # at t = 0 it is the Gaussian itself
    mine = np.asarray(radial_pulse_pressure(rp, 2, jnp.asarray(r), 0.0, 340.0, 11.0, 3.0 / 340.0))
    np.testing.assert_allclose(mine, 50.0 * np.exp(-0.5 * r**2), rtol=0, atol=1e-10 * 50.0)


@pytest.mark.parametrize("dim", [2, 3])
def test_radial_theory_solves_the_wave_equation(dim):
    # p_tt = c0^2 (p_rr + (d-1)/r p_r), by central differences in r and t
    rp = RadialPulse((0.0,) * dim, 1.0, 1.0)
    c0 = 340.0
    r = np.linspace(0.4, 6.0, 15)
    t = 0.006
    hr, ht = 1e-3, 1e-3 / c0
    p = lambda rr, tt: np.asarray(radial_pulse_pressure(rp, dim, jnp.asarray(rr), tt, c0, 11.0, 0.01))  # noqa: E731
    ptt = (p(r, t + ht) - 2 * p(r, t) + p(r, t - ht)) / ht**2
    prr = (p(r + hr, t) - 2 * p(r, t) + p(r - hr, t)) / hr**2
    pr = (p(r + hr, t) - p(r - hr, t)) / (2 * hr)
    lap = c0**2 * (prr + (dim - 1) / r * pr)
    assert np.max(np.abs(ptt - lap)) < 1e-5 * np.max(np.abs(ptt))
    if dim == 3:  # the centre's limit joins the formula continuously
        assert abs(float(p(np.array([0.0]), t)[0]) - float(p(np.array([1e-4]), t)[0])) < 1e-6


def test_standing_mode_theory():
    sc = js.mode2d()
    x = np.random.default_rng(0).uniform(0, 10, (50, 2))
    k = 2 * np.pi * np.array([2, 1]) / 10.0
    t = 0.003
    want = np.cos(x @ k) * np.cos(340.0 * np.linalg.norm(k) * t)
    np.testing.assert_allclose(np.asarray(theory_pressure(sc, x, t)), want, atol=1e-13)


def _small(dim, **kw):
    """Small scenes for path equality (every effect: viscosity, sources, motion)."""
    if dim == 2:
        return Scene(name="t2", domain=((-2.8, 2.8), (-2.8, 2.8)), dx=0.1, h=0.2,
                     radial_pulses=(RadialPulse((0.0, 0.1), 0.3, 50.0),), end_time=0.0015, error_P=50.0, **kw)
    return Scene(name="t3", domain=((-1.4, 1.4),) * 3, dx=0.1, h=0.15, radial_pulses=(RadialPulse((0.0, 0.0, 0.02), 0.15, 50.0),),
                 end_time=0.0003, error_P=50.0, courant=0.1, **kw)


CASES = [
    (2, dict(moving=False)),
    (2, dict(moving=True, viscosity="monaghan", alpha=0.2, beta=1.0)),
    (2, dict(moving=True, integrator="symplectic")),
    pytest.param(3, dict(moving=False, viscosity="monaghan", alpha=0.2, beta=1.0), marks=pytest.mark.slow),
    pytest.param(3, dict(moving=True), marks=pytest.mark.slow),
]


@pytest.mark.parametrize("dim,kw", CASES)
def test_lattice_path_equals_the_general_pair_path(dim, kw):
    sc = _small(dim, **kw)
    a = js.simulate(sc.replace(pair_path="lattice"))
    b = js.simulate(sc.replace(pair_path="general"))
    assert float(jnp.max(jnp.abs(a.final.p - a.final.p[0]))) > 1.0  # the wave has moved
    for fa, fb in zip(a.final, b.final):
        scale = float(jnp.max(jnp.abs(fb))) + 1e-300
        assert float(jnp.max(jnp.abs(fa - fb))) <= 1e-11 * scale


@pytest.mark.parametrize("periodic", [(False, True), True])
def test_lattice_path_with_sources_and_periodic_axes(periodic):
    # a strip along axis 0 (2D), periodic along axis 1 or a free box (sources need a free axis 0)
    dom = ((-2.0, 4.0), (0.0, 1.6))
    per = periodic if periodic is not True else False
    sc = Scene(name="s", domain=dom, periodic=per, dx=0.1, h=0.2, sources=(Source(-2.0, -1.0, 50.0, 300.0, 1),),
               error_region=(-1.0, 4.0), error_P=50.0, end_time=0.006, viscosity="monaghan", alpha=0.1, moving=True)
    a = js.simulate(sc.replace(pair_path="lattice"))
    b = js.simulate(sc.replace(pair_path="general"))
    assert float(jnp.max(jnp.abs(a.final.p))) > 10.0
    for fa, fb in zip(a.final, b.final):
        assert float(jnp.max(jnp.abs(fa - fb))) <= 1e-11 * (float(jnp.max(jnp.abs(fb))) + 1e-300)


def _prop(dim, dx=0.2, h=0.4, **kw):
    dom = (-4.0, 20.0) if dim == 1 else ((-4.0, 20.0), (0.0, 2.2))
    return js.propagation(domain=dom, periodic=False if dim == 1 else (False, True), dx=dx, h=h,
                          sources=(Source(-4.0, 0.0, 50.0, 50.0, 1),), error_region=(0.0, 20.0),
                          end_time=0.05, moving=False, **kw)


def test_propagation_along_axis_0_of_a_periodic_box():
    # every row of the 2D run is the same to 1e-10 (nothing in the d-dimensional code depends on the
    # row), and a row is the 1D run up to the kernel: the row sums of the 2D cubic kernel are not
    # the 1D cubic kernel, so the two differ by the scheme's own error, of which the bound says how much
    r2 = js.simulate(_prop(2))
    r1 = js.simulate(_prop(1))
    sc2 = _prop(2)
    shape = make_model(sc2).lattice.shape
    p2 = np.asarray(r2.final.p).reshape(shape)
    P = 50.0
    assert np.max(np.abs(p2 - p2[:, :1])) <= 1e-10 * P
    p1 = np.asarray(r1.final.p)
    assert p1.shape[0] == shape[0]
    th = np.asarray(theory_pressure(_prop(1), r1.final.x, r1.t))
    e1 = np.sqrt(np.mean((p1 - th) ** 2))
    e2 = np.sqrt(np.mean((p2[:, 0] - th) ** 2))
    diff = np.sqrt(np.mean((p2[:, 0] - p1) ** 2))
    assert e1 < 0.02 * P and e2 < 0.02 * P  # both follow the theory
    assert diff < 0.5 * max(e1, e2), (e1, e2, diff)  # and each other, closer than either to the theory


@pytest.mark.slow
@pytest.mark.parametrize("kernel,hdx", [("quintic", 1.0), ("cubic", 2.0)])
def test_2d_pulse_converges_at_the_kernels_order(kernel, hdx):
    # a pulse at fixed h/dx, dx halving: the fitted slope of the RMS error is the kernels' second
    # order, as in 1D (measured 2.09 quintic at h = dx, 2.0x cubic at h = 2 dx)
    errs, dxs = [], []
    for dx in (0.2, 0.1, 0.05):
        h = hdx * dx
        sup = (3.0 if kernel == "quintic" else 2.0) * h
        R = np.ceil((0.5 + 4 * 0.5 + 2 * sup + 0.1) / dx) * dx
        sc = Scene(name="c", domain=((-R, R), (-R, R)), dx=dx, h=h, kernel=kernel, courant=0.1,
                   radial_pulses=(RadialPulse((0.0, 0.0), 0.5, 1.0),), end_time=0.5 / 340.0, error_P=1.0, moving=False)
        errs.append(evaluate(sc, js.simulate(sc))["rms"])
        dxs.append(dx)
    slope = fitted_order(dxs, errs)
    assert 1.85 < slope < 2.3, (errs, slope)


@pytest.mark.slow
def test_fixed_and_moving_agree_in_2d():
    sc = js.pulse2d(domain=((-6.0, 6.0), (-6.0, 6.0)), end_time=1.0 / 340.0)
    rf = js.simulate(sc)
    rm = js.simulate(sc.replace(moving=True))
    ef, em = evaluate(sc, rf), evaluate(sc, rm)
    d = float(jnp.sqrt(jnp.mean((rf.final.p - rm.final.p) ** 2)))
    # displacements ~ p / (rho0 c0^2) * sigma (micrometres): the two runs differ by 0.7% of the
    # error against the theory (measured 1.0e-3 Pa against an RMS error of 0.144 Pa)
    assert d < 0.02 * ef["rms"], (d, ef["rms"])
    assert abs(em["rms"] / ef["rms"] - 1) < 0.01
    assert float(rm.max_displacement) > 0


def test_energy_stays_bounded_over_ten_crossings_in_the_periodic_box():
    # the oblique standing mode, ten times the time a wave takes to cross the box, symplectic integrator
    sc = js.mode2d(domain=((0.0, 4.0), (0.0, 4.0)), dx=0.2, h=0.4, end_time=10 * 4.0 / 340.0,
                   integrator="symplectic", courant=0.2, snapshots=tuple(np.linspace(0, 10 * 4.0 / 340.0, 11)))
    r = js.simulate(sc)
    from jaxsph.metrics import acoustic_energy

    E = np.asarray(acoustic_energy(r.snapshots.p, r.snapshots.u, sc))
    assert np.all(np.isfinite(E))
    assert np.max(np.abs(E / E[0] - 1)) < 0.02, E / E[0]


def test_presets_build_and_their_error_regions():
    for name in ("pulse2d", "pulses2d", "pulse3d", "mode2d", "propagation2d"):
        sc = js.PRESETS[name]()
        from jaxsph.metrics import scene_error_mask

        m = scene_error_mask(sc)
        assert 0 < m.sum() <= len(m)
    sc = js.pulse2d()
    x0 = make_model(sc).lattice.x0
    m = scene_error_mask(sc)
    r = np.linalg.norm(x0, axis=1)
    assert np.all(r[m] <= 340.0 * sc.end_time + 4.0 + 1e-9) and np.any(~m)


# ---------------------------------------------------------------- anisotropy
@pytest.mark.parametrize("nums,dx", [pytest.param((1, 0), 0.1, marks=pytest.mark.slow), ((1, 1), 0.1),
                                     pytest.param((2, 1), 0.1, marks=pytest.mark.slow),
                                     pytest.param((2, 1), 0.2, marks=pytest.mark.slow)])
def test_standing_mode_phase_speed_measured_equals_the_analysis(nums, dx):
    # the mode's frequency, read from the run, against the d-dimensional dispersion analysis at the
    # run's own Courant number; they differ by the nonlinearity of p/rho^2 (~2 drho/rho0 ~ 2e-5 of
    # the speed at 1 Pa): measured differences 3e-6 to 5e-5
    from jaxsph.analysis import anisotropy, discrete_phase_error
    from jaxsph.metrics import mode_phase_speed_error

    L = 4.0
    k = 2 * np.pi * np.array(nums) / L
    T = 2 * np.pi / (340.0 * np.linalg.norm(k))
    sc = js.mode2d(domain=((0.0, L), (0.0, L)), dx=dx, h=2 * dx, mode=StandingMode(nums, 1.0), end_time=T,
                   snapshots=tuple(np.linspace(0, T, 21)))
    measured = mode_phase_speed_error(sc, js.simulate(sc))
    analysed = float(discrete_phase_error("cubic", 2.0, "liu", sc.dt * sc.c0 / sc.h, k * dx)[0])
    assert abs(measured - analysed) < 2e-5 + 2e-4 * abs(analysed), (measured, analysed)
    # the semi-discrete error depends on the angle: along the diagonal it differs from along an axis
    an = anisotropy("cubic", 2.0, float(np.linalg.norm(k * dx)), [0.0, np.pi / 4])
    assert an["phase_error"][0] != pytest.approx(an["phase_error"][1], rel=1e-3)
    assert abs(an["turn"][0]) < 1e-14 and abs(an["turn"][1]) < 1e-14  # k_e is parallel to k on axes and diagonals


def test_k_e_turns_away_from_k_off_the_axes_and_diagonals():
    from jaxsph.analysis import anisotropy, effective_wavenumber

    an = anisotropy("cubic", 3.25, 1.5, np.linspace(0.05, np.pi / 4 - 0.05, 9))
    assert np.all(np.abs(an["turn"]) > 1e-6)
    # the lattice's mirror symmetry about the diagonal: the turn is odd about pi/4, the speed even
    a = np.linspace(0.05, np.pi / 4 - 0.05, 5)
    lo, hi = anisotropy("cubic", 3.25, 1.5, a), anisotropy("cubic", 3.25, 1.5, np.pi / 2 - a)
    np.testing.assert_allclose(lo["turn"], -hi["turn"], atol=1e-14)
    np.testing.assert_allclose(lo["phase_error"], hi["phase_error"], atol=1e-14)
    # at long waves the phase-speed error tends to the lattice's first moment of the kernel gradient,
    # M = -sum_l l_x dW/dx(l) dx^2, minus 1: not 0 in 2D even at an integer h/dx (the disc's edge
    # cuts the lattice), a floor that a finer dx at fixed h/dx does not remove
    from jaxsph.analysis import lattice_offsets
    from jaxsph.kernels import get_kernel

    for kernel, hdx in (("cubic", 2.0), ("quintic", 1.0)):
        l = lattice_offsets(kernel, hdx, 2).astype(float)
        r = np.linalg.norm(l, axis=1)
        M = -np.sum(l[:, 0] ** 2 * np.asarray(get_kernel(kernel).dWdr(r, hdx, 2)) / r)
        floor = anisotropy(kernel, hdx, 1e-3, [0.0])["phase_error"][0]
        assert abs(floor - (M - 1)) < 1e-6 and abs(M - 1) > 1e-4, (kernel, floor, M - 1)
    assert abs(effective_wavenumber("cubic", 2.0, 1e-3)[0] / 1e-3 - 1) < 1e-6  # 1D: exact at an integer h/dx


# ---------------------------------------------------------------- stability
@pytest.mark.slow
def test_measured_2d_stability_limit_equals_the_analysed_one():
    # symplectic, cubic at h = 2 dx, a 20 x 20 periodic lattice: bisection on the energy growth of the
    # standing mode (round-off seeds the fastest mode) against max |k_e| over the lattice's own
    # wavevectors; measured 1.8873 against 1.8853 (0.1%); over the whole Brillouin zone 1.8839
    from jaxsph.analysis import stability_limit
    from jaxsph.cost import measured_stability_limit

    sc = js.mode2d(domain=((0.0, 4.0), (0.0, 4.0)), dx=0.2, h=0.4)
    an = stability_limit("cubic", 2.0, "symplectic", dim=2, shape=(20, 20))["courant"]
    m = measured_stability_limit("cubic", "symplectic", False, run_length=400 * 1.9 * sc.h / 340, scene=sc,
                                 lo=1.7, hi=2.1, iterations=6)
    assert abs(m / an - 1) < 0.005, (m, an)
    assert stability_limit("cubic", 2.0, "symplectic", dim=2)["courant"] < stability_limit("cubic", 2.0, "symplectic")["courant"]


def test_2d_hard_cases_at_0_9_and_1_1_of_the_limit():
    from jaxsph.analysis import stability_limit
    from jaxsph.cost import energy_growth
    from jaxsph.solver import UnstableCourantWarning

    lim = stability_limit("cubic", 2.0, "symplectic", dim=2)["courant"]
    base = js.mode2d(domain=((0.0, 4.0), (0.0, 4.0)), dx=0.2, h=0.4, integrator="symplectic",
                     mode=StandingMode((1, 0), 1.0))
    T = 300 * lim * base.h / base.c0
    ok = base.replace(courant=0.9 * lim, end_time=T)
    assert abs(energy_growth(ok)) < 0.01
    bad = base.replace(courant=1.1 * lim, end_time=T)
    with pytest.warns(UnstableCourantWarning, match="in 2D"):
        with pytest.raises(js.SimulationError, match=r"unstable at step \d+"):
            js.simulate(bad)


def test_float32_against_float64_in_2d():
    sc = js.pulse2d(domain=((-6.0, 6.0), (-6.0, 6.0)), end_time=1.0 / 340.0)
    r64 = js.simulate(sc)
    r32 = js.simulate(sc.replace(dtype="float32"))
    assert r32.final.p.dtype == jnp.float32
    d = float(jnp.max(jnp.abs(r32.final.p.astype(jnp.float64) - r64.final.p))) / 50.0
    e64, e32 = evaluate(sc, r64)["rms"], evaluate(sc.replace(dtype="float32"), r32)["rms"]
    # measured: max |p32 - p64| = {d32} of A; RMS errors agree to {rel32}
    assert d < 1e-4, d
    assert abs(e32 / e64 - 1) < 1e-3, (e32, e64)


# ---------------------------------------------------------------- calibration and cost in 2D
@pytest.mark.slow
def test_calibration_by_gradient_on_the_two_pulse_scene():
    # forward mode on a smaller two-pulse scene: the gradient equals a central finite difference, and
    # the calibration walks from alpha = 0.2 down to the brute-force scan's minimum, alpha = 0 (in 2D,
    # with fixed and with moving particles, Monaghan's term only adds error to these pulses: on the
    # pulses2d preset at half its length eps_pre is 2.94e-5 at alpha = 0, 3.48e-5 at 0.1, 4.04e-5 at 0.2)
    from jaxsph.scene import RadialPulse

    sc = js.pulses2d(alpha=0.1, radial_pulses=(RadialPulse((-1.0, 0.0), 0.5, 50.0), RadialPulse((1.0, 0.25), 0.5, 20.0)),
                     domain=((-4.8, 4.8), (-3.8, 4.1)), end_time=1.0 / 340.0)
    v, g = js.value_and_grad(sc, 0.1, 0.0, free=("alpha",))
    h = 1e-4
    lp, lm = (js.value_and_grad(sc, 0.1 + s, 0.0, free=("alpha",))[0] for s in (h, -h))
    fd = (float(lp) - float(lm)) / (2 * h)
    assert float(g[0]) > 0 and abs(float(g[0]) / fd - 1) < 1e-5, (float(g[0]), fd)
    scan = js.landscape(sc, [0.0, 0.05, 0.1, 0.2], [0.0])[:, 0]
    assert int(np.argmin(scan)) == 0 and np.all(np.diff(scan) > 0)
    cal = js.calibrate(sc, free=("alpha",), start=(0.2, 0.0), iterations=10, learning_rate=8.0)
    assert cal.alpha < 0.02 and cal.eps_pre < scan[1], (cal.alpha, cal.eps_pre, scan)


def test_the_gradient_through_a_moving_radial_pulse_is_finite_and_matches_differences():
    # a moving particle sits at the pulse's centre and stays there by symmetry: the theory's
    # |x - centre| must not pass sqrt's infinite derivative there into d eps/d alpha
    from jaxsph.gradients import value_and_grad_lanes

    sc = js.pulse2d(dx=0.1, end_time=0.0003, moving=True, viscosity="monaghan", alpha=0.1, beta=0.5,
                    domain=((-5.1, 5.1),) * 2)  # the box that holds the run (10,609 particles)
    x0 = np.asarray(make_model(sc).lattice.x0)
    assert np.min(np.sum(x0**2, axis=1)) == 0.0  # the lattice holds the centre
    d = 1e-3
    (_, g), (lo, _), (hi, _) = value_and_grad_lanes(sc, [(0.1, 0.5), (0.1 - d, 0.5), (0.1 + d, 0.5)],
                                                    free=("alpha",), strategy="sequential")[0]
    assert np.isfinite(float(g[0])) and float(g[0]) != 0.0
    assert float(g[0]) == pytest.approx((float(hi) - float(lo)) / (2 * d), rel=1e-5)


# ---------------------------------------------------------------- a 1D scene in 2D and 3D
@pytest.mark.parametrize("d", [2, pytest.param(3, marks=pytest.mark.slow)])
def test_an_extruded_plane_wave_runs_on_the_d_dimensional_lattice_its_analysis_gives(d):
    # a 1D standing mode (10 particles per wavelength) extruded to d dimensions: the wave stays
    # uniform along the new axes, and its measured frequency is the d-dimensional dispersion
    # analysis' for k along axis 0 (the kernel's sums over the d-dimensional lattice), not the 1D
    # one: phase errors 1D -0.2342, 2D -0.2252, 3D -0.2141, apart by 100x the tolerance
    from jaxsph.analysis import discrete_phase_error
    from jaxsph.metrics import mode_phase_speed_error
    from jaxsph.scene import extrude

    L, dx, m = 4.0, 0.2, 2
    k = 2 * np.pi * m / L
    T = 2 * np.pi / (340.0 * k)
    base = Scene(name="mode1d", domain=((0.0, L),), periodic=True, dx=dx, h=2 * dx, kernel="cubic", end_time=T,
                 mode=StandingMode((m,), 1.0), error_P=1.0, moving=False, snapshots=tuple(np.linspace(0, T, 21)))
    assert extrude(base, 1) is base
    sc = extrude(base, d)
    assert sc.dim == d and sc.periodic_axes == (True,) * d
    # the narrowest strip with no pair counted twice: the kernel reaches 5 sites, so 11 sites
    assert [round((hi - lo) / dx) for lo, hi in sc.domain[1:]] == [11] * (d - 1)
    r = js.simulate(sc)
    p = np.asarray(r.final.p).reshape([round((hi - lo) / dx) for lo, hi in sc.domain])
    assert np.max(np.abs(p - p[(slice(None),) + (slice(0, 1),) * (d - 1)])) < 1e-12
    measured = mode_phase_speed_error(sc, r)

    def analysed(dim):
        kv = np.zeros(dim)
        kv[0] = k * dx
        return float(discrete_phase_error("cubic", 2.0, "liu", sc.dt * sc.c0 / sc.h, kv)[0])

    assert abs(measured - analysed(d)) < 2e-5 + 2e-4 * abs(analysed(d)), (d, measured, analysed(d))
    assert abs(measured - analysed(1)) > 5e-3


def test_extruding_the_propagation_scene_gives_the_2d_preset_and_bad_extensions_are_refused():
    from jaxsph.scene import extrude

    one = js.propagation(dx=0.2, h=0.4, moving=False)
    two = extrude(one, 2)
    assert two.replace(name="propagation2d") == js.propagation2d()
    with pytest.raises(ValueError, match="dim: got 4; valid dimensions are 1, 2 and 3"):
        extrude(one, 4)
    with pytest.raises(ValueError, match="only a 1D scene"):
        extrude(js.pulse2d(), 3)
    with pytest.raises(ValueError, match="radial pulse"):
        extrude(js.rigid_end(), 2)
