"""Hard cases stay numerically stable, or are reported: Courant numbers around
the analysed limit, long runs, coarse spacing, strong viscosity, float32,
a 1000:1 amplitude ratio, large displacements."""
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxsph as js
from jaxsph.analysis import courant_warning, dispersion, liu_practical_limit, stability_limit
from jaxsph.analytic import initial_fields, theory_pressure
from jaxsph.metrics import acoustic_energy, evaluate
from jaxsph.pairs import make_lattice
from jaxsph.solver import UnstableCourantWarning

LONG = 2.5  # ten times the propagation scene's duration (s)


def energy_growth(sc, res):
    x0 = make_lattice(sc).x0
    p0, u0 = initial_fields(sc, jnp.asarray(x0))
    e0 = float(acoustic_energy(p0, u0, sc))
    return float(acoustic_energy(res.final.p, res.final.u, sc)) / e0 - 1


def finite_loss_gradient(sc):
    run = js.make_run(sc.replace(viscosity="monaghan"))
    p = js.default_params(sc)

    def loss(a):
        r = run(p._replace(alpha=a))
        return jnp.sqrt(jnp.mean((r.final.p - theory_pressure(sc, r.final.x[:, 0], r.t)) ** 2))

    return np.isfinite(float(jax.jit(jax.grad(loss))(jnp.asarray(sc.alpha + 0.01))))  # one program, not op by op


def test_analysis_matches_measured_phase_speed():
    # the cubic at h/dx = 3.25: semi-discrete phase-speed error at long waves +1.4e-3, the floor the
    # convergence run measured (README); at h/dx = 3 it vanishes as k dx -> 0
    d = dispersion("cubic", 3.25, "liu", 0.04, n_k=512)
    assert 1.0e-3 < d["phase_error_semi"][0] < 1.8e-3
    d3 = dispersion("cubic", 3.0, "liu", 0.04, n_k=512)["phase_error_semi"]
    assert abs(d3[0]) < 1e-4 and d3[1] / d3[0] == pytest.approx(4.0, rel=0.01)  # O((k h)^2): second order


def test_symplectic_stable_at_0_9_and_reported_at_1_1_of_its_limit():
    lim = stability_limit("cubic", 3.25, "symplectic")["courant"]
    assert 1.9 < lim < 1.95  # measured 1.925
    sc = js.pulse(integrator="symplectic", courant=0.9 * lim, end_time=LONG, moving=False)
    r = js.simulate(sc)
    assert bool(jnp.all(jnp.isfinite(r.final.p)))
    assert abs(energy_growth(sc, r)) < 0.01  # measured -0.75% over 2.5 s: bounded, no growth
    assert finite_loss_gradient(sc.replace(end_time=0.1))
    bad = js.pulse(integrator="symplectic", courant=1.1 * lim, end_time=LONG, moving=False)
    with pytest.warns(UnstableCourantWarning, match="von Neumann limit"):
        with pytest.raises(js.SimulationError, match=r"unstable at step \d+ .*von Neumann limit"):
            js.simulate(bad)


def test_liu_is_weakly_unstable_everywhere_and_bounded_at_the_study_courant():
    lim = stability_limit("cubic", 3.25, "liu")
    assert lim["weakly_unstable"] and lim["courant"] == 0.0
    d = dispersion("cubic", 3.25, "liu", 0.04)
    theta = d["k_eff"] * 0.04 * 3.25  # omega dt of each mode
    resolved = theta > 0.01  # where theta^4/4 is above round-off
    assert resolved.sum() > 50 and np.all(d["growth"][resolved] > 0)  # |G| > 1 wherever it can be seen
    assert np.all(d["growth"] > -1e-15)  # and never below 1
    # practical limit: fastest mode grows <= 1% over 2.5 s at C <= 0.0173 (analysis); measured, the
    # pulse's energy stays within 1e-4 over 2.5 s at the study's C = 0.04 (its fast modes are barely seeded)
    cp = liu_practical_limit("cubic", 3.25, lambda c: int(round(LONG / (c * 0.13 / 340))))
    assert 0.015 < cp < 0.02
    for C in (cp, 0.04):
        sc = js.pulse(courant=C, end_time=LONG, moving=False)
        r = js.simulate(sc)
        assert abs(energy_growth(sc, r)) < 1e-3
    # and it is reported where the growth becomes large
    with pytest.warns(UnstableCourantWarning, match="weakly unstable"):
        with pytest.raises(js.SimulationError, match="unstable at step"):
            js.simulate(js.pulse(courant=0.4, end_time=LONG, moving=False))


def test_coarse_spacing_high_frequency_stays_stable():
    # 6 particles per wavelength (lambda = 0.24 m at dx = 0.04): accuracy is poor by nature, stability holds
    omega = 2 * np.pi * 340 / 0.24
    sc = js.propagation(sources=(js.Source(-10.0, 0.0, 50.0, omega, 1),), end_time=0.02, moving=False)
    r = js.simulate(sc)
    assert float(r.peak_drho) * 340**2 <= 50.0 * (1 + 1e-9)  # nothing exceeds the driven amplitude
    assert finite_loss_gradient(sc.replace(end_time=0.005))


@pytest.mark.parametrize("alpha,beta", [pytest.param(5.0, 10.0, marks=pytest.mark.slow), (1.0, 2.0)])
def test_strong_viscosity_dissipates_without_instability(alpha, beta):
    sc = js.pulse(alpha=alpha, beta=beta, end_time=LONG, moving=False)
    r = js.simulate(sc)
    g = energy_growth(sc, r)
    assert -1.0 < g < -0.5  # measured -0.91 and -0.88: damped, never grown
    assert finite_loss_gradient(sc.replace(end_time=0.05))


def test_float32_long_run_drift_from_float64():
    a = js.simulate(js.pulse(end_time=LONG, moving=False))
    b = js.simulate(js.pulse(end_time=LONG, moving=False, dtype="float32"))
    # measured over 2.5 s (166 passes of the domain's length): max |p32 - p64| = 3.8e-5 P (moving particles)
    assert float(jnp.max(jnp.abs(b.final.p.astype(jnp.float64) - a.final.p))) / 50.0 < 2e-4


def test_amplitude_ratio_1000_to_1_is_stable():
    small_src = js.Source(70.0, 80.0, 0.03, 100.0, -1)
    sc = js.interference(sources=(js.Source(-10.0, 0.0, 30.0, 100.0, 1), small_src), snapshots=(), moving=False)
    r = js.simulate(sc)
    e = evaluate(sc, r)
    assert e["linf"] < 0.15
    # the big wave's smeared front leaks ~0.27 Pa ahead of itself, 9x the small wave, so the
    # small wave is not resolved in the field itself; by (near) linearity it is in the
    # difference between this run and the same run without the small source
    big = js.simulate(sc.replace(sources=sc.sources[:1]))
    x = np.asarray(r.final.x[:, 0])
    diff = np.asarray(r.final.p) - np.asarray(big.final.p)
    th_small = np.asarray(theory_pressure(sc.replace(sources=(small_src,)), x, float(r.t)))
    ahead = (x > 52) & (x < 69)  # ahead of the 30 Pa front at 51 m: only the 0.03 Pa wave
    assert np.max(np.abs(th_small[ahead])) > 0.029
    # measured: 0.74% of its amplitude (the small wave's own dispersion error); 100% if it were lost
    assert np.max(np.abs(diff[ahead] - th_small[ahead])) < 0.1 * 0.03


def test_large_displacement_near_the_pair_limit_and_tensile_regime():
    # 70 Pa: displacements reach 8.3 mm of the 10 mm the pairs allow
    sc = js.propagation(sources=(js.Source(-10.0, 0.0, 70.0, 50.0, 1),), error_P=70.0)
    r = js.simulate(sc)
    assert 0.007 < float(r.max_displacement) < 0.01
    x, p = np.asarray(r.final.x[:, 0]), np.asarray(r.final.p)
    th = np.asarray(theory_pressure(sc, x, float(r.t)))
    m = (x > 0) & (x < 80)
    rms = lambda s: np.sqrt(np.mean((p[s] - th[s]) ** 2))  # noqa: E731
    # no tensile instability: the negative-pressure half-waves are no less accurate than the positive
    assert rms(m & (th < 0)) < rms(m & (th > 0))
    # 100 Pa: 11.8 mm, reported
    with pytest.raises(js.SimulationError, match="validity of their fixed pairs"):
        js.simulate(js.propagation(sources=(js.Source(-10.0, 0.0, 100.0, 50.0, 1),), error_P=100.0))


@pytest.mark.slow
@pytest.mark.parametrize("integrator", ["liu", "symplectic"])
def test_every_integrator_on_the_full_propagation_scene_moving_no_viscosity(integrator):
    sc = js.propagation(integrator=integrator)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnstableCourantWarning)
        r = js.simulate(sc)
    e = evaluate(sc, r)
    assert e["eps_pre"] < 2.2e-4 and float(r.peak_drho) * 340**2 < 1.1 * 50  # no blow-up behind the front


def test_study_settings_carry_no_warning():
    for sc in (js.propagation(), js.interference(), js.propagation(integrator="symplectic")):
        assert courant_warning(sc) is None
