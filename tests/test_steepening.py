"""The steepening sine against its exact solution (Fubini before the shock, the weak-shock
solution after it): the consistent form's accuracy, its convergence, the background-pressure
error of the symmetric form, and the viscosity the shock needs."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxsph import SimulationError
from jaxsph.gas.steepening import simulate_wave, steepening, wave_errors

jax.config.update("jax_enable_x64", True)


def _err(**kw):
    sc = steepening(**kw)
    return wave_errors(sc, simulate_wave(sc))


def test_before_the_shock_the_consistent_form_meets_fubini():
    """Air, u0 = 10 m/s, 400 particles a wavelength, h = Δx (docs/steepening.md's choice):
    RMS(u − u_exact)/u0 7.6e-4 at σ = 0.5 (goal 2e-3) and 1.90e-2 at σ = 0.9 (goal 2e-2);
    the pressure's error over ρ0 c0 u0 the same."""
    e5, e9 = _err(sigma_end=0.5), _err(sigma_end=0.9)
    assert e5["rms_u"] < 2e-3 and e9["rms_u"] < 2e-2
    assert abs(e5["rms_p"] / e5["rms_u"] - 1) < 0.05
    # the harmonics Fubini gives: the second and third within 1% at sigma 0.5
    b, be = np.array(e5["harmonics"][:3]), np.array(e5["harmonics_exact"][:3])
    np.testing.assert_allclose(b, be, rtol=1e-2)


def test_the_error_falls_as_the_square_of_the_spacing_before_the_shock():
    """σ = 0.5: 200 → 400 → 800 particles a wavelength; the fitted order is 2 (measured 2.0)."""
    n = np.array([200, 400, 800])
    e = np.array([_err(sigma_end=0.5, particles=int(k))["rms_u"] for k in n])
    order = -np.polyfit(np.log(n), np.log(e), 1)[0]
    assert 1.7 < order < 2.4, (e, order)


def test_the_symmetric_form_carries_the_background_pressure_s_error():
    """The symmetric momentum form sums the absolute pressure P0 + δp: its zeroth-order error
    on the background, ~(kh)² P0/(ρ0 c0 u0), is 3e-2 of u0 already at σ = 0.1, against the
    consistent form's 3e-4 (only differences of δp enter)."""
    sym, con = _err(sigma_end=0.1, form="symmetric"), _err(sigma_end=0.1)
    assert sym["rms_u"] > 1e-2 > 30 * con["rms_u"]


def test_float32_evolves_the_perturbation():
    """δρ, not ρ: at 0.5 m/s (δρ/ρ0 = 1.5e-3) over 7,318 steps float32's error is float64's to
    1e-5 u0 (measured 6e-6: 5.2046e-2 and 5.2052e-2, the error itself the long run's dispersion)."""
    kw = dict(sigma_end=0.2, amplitude=0.5, particles=100, alpha=0.02)
    a, b = _err(**kw), _err(**kw, dtype="float32")
    assert abs(b["rms_u"] - a["rms_u"]) < 3e-5  # float32 round-off, 6e-8 a step, as a random walk: 5e-6


def test_after_the_shock_the_viscosity_is_the_physics():
    """σ = 3: without viscosity the wave breaks into noise (its peak 3x the sawtooth's); with
    Monaghan α 0.2 the first two harmonics are within 1% and 3% of the weak-shock solution's
    (measured −0.5%, −1.8%) and L1(u)/u0 is 2.2e-2."""
    none, visc = _err(sigma_end=3.0), _err(sigma_end=3.0, alpha=0.2)
    assert none["peak"] > 2 * none["peak_exact"] and none["l1_u"] > 0.2
    b, be = np.array(visc["harmonics"][:3]), np.array(visc["harmonics_exact"][:3])
    assert abs(b[0] / be[0] - 1) < 0.01 and abs(b[1] / be[1] - 1) < 0.03
    assert visc["l1_u"] < 0.03 and abs(visc["peak_exact"] - 0.7596) < 0.01


def test_a_run_that_goes_unstable_names_its_step():
    with pytest.raises(SimulationError, match=r"step \d+ of \d+ \(sigma = .*\): (particles crossed|a value is not finite)"):
        simulate_wave(steepening(sigma_end=0.2, courant=1.9, particles=100))


@pytest.mark.parametrize("field,value", [("eos", "ideal_gas"), ("form", "x"), ("amplitude", 0.0),
                                         ("amplitude", 1e4), ("particles", 10), ("sigma_end", -1.0),
                                         ("courant", 0.0), ("eta", 0.0), ("alpha", -1.0), ("dtype", "float16")])
def test_bad_fields_are_named(field, value):
    with pytest.raises(ValueError, match=rf"^{field}: "):
        steepening(**{field: value})


def test_the_gradient_after_the_shock_is_central_differences():
    """dJ/d(alpha, beta), J = L1(u)/u0 at σ = 1.5 (past the shock), through 2,400 steps and the
    exact solution's slope at the particles: central differences in float64 agree to 1e-4
    (measured 1.5e-6)."""
    from jaxsph.gas.wave_calibrate import _objective_fn, wave_objective

    sc = steepening(sigma_end=1.5, particles=100, alpha=0.3, beta=0.5)
    th = np.array([0.3, 0.5])
    v, g = wave_objective(sc).value_and_grad(th)
    f = jax.jit(lambda t: _objective_fn(sc, ("alpha", "beta"))(t)[0])
    fd = []
    for i in range(2):
        e = np.zeros(2)
        e[i] = 1e-5
        fd.append((float(f(th + e)) - float(f(th - e))) / 2e-5)
    np.testing.assert_allclose(g, fd, rtol=1e-4)
    assert abs(v - float(f(th))) < 1e-12 * v


@pytest.mark.slow
def test_calibration_moves_alpha_downhill_and_reports_beta_s_weight():
    from jaxsph.gas.wave_calibrate import calibrate_wave

    sc = steepening(sigma_end=1.5, particles=100, alpha=0.05, beta=0.0)
    cal = calibrate_wave(sc, iterations=6)
    assert cal.l1_u < 0.8 * cal.l1_u_start
    assert cal.values["alpha"] > 0.05
    # at 10 m/s (Mach 0.03) beta's term is second order in the jump: it moves J far less than alpha's
    assert abs(cal.sensitivity["beta"]) < 0.1 * abs(cal.sensitivity["alpha"])
    with pytest.raises(ValueError, match="free"):
        calibrate_wave(sc, free=("gamma",))


@pytest.mark.slow
def test_what_accuracy_costs_converges_at_second_order_before_the_shock_and_first_after():
    """jaxsph cost steepening's rows at 50 and 100 particles a wavelength: the consistent form's
    error halves twice per doubling before the shock and once after it (measured 1.97 and 0.97
    over 50-200); the symmetric form does not converge (its background error)."""
    from jaxsph.gas.wave_cost import wave_cost, wave_orders

    rows = wave_cost(repeats=1, counts=(50, 100))
    assert all(r["status"] == "ok" and r["run_s"] > 0 for r in rows) and len(rows) == 16
    o = wave_orders(rows)
    assert 1.6 < o["before the shock (sigma 0.5): base: consistent, cubic, h = dx"] < 2.4
    assert 0.7 < o["after the shock (sigma 3, alpha 0.276): base: consistent, cubic, h = dx"] < 1.3
    assert abs(o["before the shock (sigma 0.5): symmetric form"]) < 0.3


def test_the_switch_raises_alpha_at_the_shock_and_lets_it_decay_elsewhere():
    """Morris & Monaghan's α_i: its rate is zero at α_min without compression, pulls α towards
    α_max where the flow compresses and back to α_min at ℓ c/h.  After the shock (σ 1.5) α_i
    peaks at the shock and the smooth wave keeps α_min; but the peak is 0.098 of α_max 1
    (docs/steepening.md): a particle crosses this weak shock in about 4h/c0, while α rises at the
    rate |∇·u| ~ Δu/4h, Δu/c0 = 0.04 times slower."""
    from jaxsph.gas.steepening import switch_rate

    r = np.asarray(switch_rate(jnp.array([0.1, 0.1, 0.5]), jnp.array([0.0, -200.0, 0.0]), 340.0, 0.01, 0.1, 1.0, 0.1))
    np.testing.assert_allclose(r, [0.0, 200.0 * 0.9, -0.4 * 0.1 * 340.0 / 0.01], rtol=1e-14)
    sc = steepening(sigma_end=1.5, particles=200, switch=True, alpha_min=0.05, alpha_max=1.0)
    res = simulate_wave(sc)
    a, x, u = (np.asarray(v) for v in (res.alpha, res.x, res.u))
    dudx = np.gradient(u, x)
    shock = np.argmin(dudx)                         # the steepest fall of u
    assert abs(int(np.argmax(a)) - shock) <= 4 and 0.08 < a.max() < 0.2 and np.median(a) < 0.055
    assert a.min() >= 0.05 - 1e-12
    off = simulate_wave(sc.replace(switch=False, alpha=0.05))   # the constant floor alone rings more
    assert wave_errors(sc, res)["peak"] < wave_errors(sc, off)["peak"]


def test_the_switch_s_gradient_is_central_differences():
    """dJ/d(α_min, α_max, ℓ) through the switch, σ 1.5, 100 particles: central differences
    in float64 to 1e-4."""
    from jaxsph.gas.wave_calibrate import _objective_fn, wave_objective

    free = ("alpha_min", "alpha_max", "ell")
    sc = steepening(sigma_end=1.5, particles=100, switch=True, alpha_min=0.2, alpha_max=0.6, ell=0.05)
    th = np.array([0.2, 0.6, 0.05])
    v, g = wave_objective(sc, free).value_and_grad(th)
    f = jax.jit(lambda t: _objective_fn(sc, free)(t)[0])
    fd = []
    for i in range(3):
        e = np.zeros(3)
        e[i] = 1e-5
        fd.append((float(f(th + e)) - float(f(th - e))) / 2e-5)
    np.testing.assert_allclose(g, fd, rtol=1e-4, atol=1e-6 * v)
    with pytest.raises(ValueError, match="switch"):
        wave_objective(steepening(sigma_end=1.5, particles=100), free)
