"""The finite-amplitude sine's exact solution: Fubini's series, the implicit simple wave it
sums, the weak-shock solution after the shock, and their harmonics."""
import numpy as np
import pytest

from jaxsph import analytic
from jaxsph import exact_wave as W


@pytest.mark.parametrize("sigma,issue", [(2.0, 0.947), (3.0, 0.759), (5.0, 0.519)])
def test_the_sawtooth_amplitude_is_sin_phi_star(sigma, issue):
    """u0 sin φ*, φ* + σ sin φ* = π: the values quoted to three digits (0.947 at σ 2, 0.759 at 3;
    at 5 the root is 0.51915, which three digits give as 0.519), tending to π/(1 + σ)."""
    a = W.sawtooth_amplitude(sigma)
    phi = W.sawtooth_phase(sigma)
    assert abs(phi + sigma * np.sin(phi) - np.pi) < 1e-14 and 0 < phi < np.pi
    assert issue <= a < issue + 1e-3
    assert abs(a - np.pi / (1 + sigma)) < 0.3 * np.pi / (1 + sigma) ** 2 + 0.01
    assert W.sawtooth_amplitude(0.5) == 0.0
    big = W.sawtooth_amplitude(200.0)
    assert abs(big / (np.pi / 201.0) - 1) < 1e-4


@pytest.mark.parametrize("sigma", [0.1, 0.3, 0.5])
def test_fubini_sums_the_implicit_solution(sigma):
    """Before the shock Fubini's series is the implicit solution w = sin(ξ − σ w): the two
    agree to round-off, and w solves its own equation to round-off."""
    xi = np.linspace(-np.pi, np.pi, 801)
    w = W.simple_wave(xi, sigma)
    assert np.max(np.abs(w - np.sin(xi - sigma * w))) < 1e-14
    assert np.max(np.abs(W.fubini(xi, sigma, 200) - w)) < 1e-13


def test_fubini_converges_slowly_near_the_shock():
    """At σ = 0.9 the amplitudes fall as exp(−n (arccosh(1/σ) − sqrt(1 − σ²))): 400 terms
    leave 1.5e-8, 100 terms more."""
    xi = np.linspace(-np.pi, np.pi, 801)
    w = W.simple_wave(xi, 0.9)
    e400, e100 = (np.max(np.abs(W.fubini(xi, 0.9, n) - w)) for n in (400, 100))
    assert e400 < 1e-7 < e100


@pytest.mark.parametrize("sigma", [0.2, 0.6, 0.95])
def test_the_branch_harmonics_are_fubini_s_before_the_shock(sigma):
    """The weak-shock solution's harmonics (quadrature over the branch, any σ) equal Fubini's
    2 J_n(nσ)/(nσ) (Bessel functions) where both hold."""
    np.testing.assert_allclose(W.wave_harmonics(sigma, 10), W.fubini_harmonics(sigma, 10), rtol=0, atol=1e-13)


def test_after_the_shock_the_solution_is_a_steepened_branch_with_a_jump_at_pi():
    sigma = 3.0
    xi = np.linspace(-np.pi, np.pi, 2001)[1:-1]
    w = W.simple_wave(xi, sigma)
    assert np.max(np.abs(w - np.sin(xi - sigma * w))) < 1e-13      # still the implicit solution
    a = W.sawtooth_amplitude(sigma)
    assert abs(w[-1] - a) < 1e-2 and abs(w[0] + a) < 1e-2           # the jump ±u0 sin φ* at ±π
    assert np.all(np.diff(w[np.abs(xi) < 3.0]) > 0)                # rising everywhere but at the shock
    np.testing.assert_allclose(w, -W.simple_wave(-xi, sigma), atol=1e-15)
    # its harmonics, from samples of the field, against the quadrature: the jump makes the
    # trapezoidal rule first order, 1e-6 at 4000 samples
    x = np.linspace(0, 2 * np.pi, 4000, endpoint=False)
    np.testing.assert_allclose(W.harmonics_of(x, W.simple_wave(x, sigma)), W.wave_harmonics(sigma), atol=3e-6)
    # a sawtooth w = a ξ/π: its harmonics tend to 2 a/(nπ) (−1)^(n+1) as σ grows
    b = W.wave_harmonics(50.0, 5)
    a50 = W.sawtooth_amplitude(50.0)
    np.testing.assert_allclose(b, [2 * a50 / (n * np.pi) * (-1) ** (n + 1) for n in range(1, 6)], rtol=0.05)


def test_energy_decays_only_after_the_shock():
    """Σ B_n²/2 is the mean of w² (Parseval): conserved before the shock (1/2), lost after it."""
    for s in (0.3, 0.9):
        assert abs(0.5 * np.sum(W.fubini_harmonics(s, 2000) ** 2) - 0.5) < 2e-3
    e = [0.5 * np.sum(W.wave_harmonics(s, 400, 2000) ** 2) for s in (1.5, 3.0, 5.0)]
    assert 0.5 > e[0] > e[1] > e[2] > 0


def test_the_riemann_invariant_gives_a_right_going_state():
    """Isentropic: c − (γ−1)u/2 = c0 (the left-going invariant constant); linear EOS: ρ = ρ0
    exp(u/c0), so that dρ/ρ = du/c0 on the simple wave."""
    u = np.linspace(-30, 30, 7)
    rho, p = W.riemann_invariant_state(u, "isentropic", 343.0, 1.2, 1.4, 101325.0)
    c = np.sqrt(1.4 * p / rho)
    c0 = np.sqrt(1.4 * 101325.0 / 1.2)
    rho2, _ = W.riemann_invariant_state(u, "isentropic", c0, 1.2, 1.4, 101325.0)
    c2 = np.sqrt(1.4 * (101325.0 * (rho2 / 1.2) ** 1.4) / rho2)
    np.testing.assert_allclose(c2 - 0.2 * u, c0, rtol=1e-13)
    assert np.all(np.diff(c) > 0)
    rl, pl = W.riemann_invariant_state(u, "linear", 343.0, 1.2)
    np.testing.assert_allclose(np.log(rl / 1.2) * 343.0, u, rtol=1e-13)
    np.testing.assert_allclose(pl, 343.0**2 * (rl - 1.2), rtol=1e-13)
    with pytest.raises(ValueError, match="eos"):
        W.riemann_invariant_state(u, "ideal_gas", 343.0, 1.2)


def test_analytic_reexports_the_wave():
    assert analytic.simple_wave is W.simple_wave and analytic.fubini_harmonics is W.fubini_harmonics


@pytest.mark.parametrize("sigma", [0.5, 3.0])
def test_the_slope_is_the_branch_s(sigma):
    xi = np.linspace(-3.0, 3.0, 301)
    w, dw = W.simple_wave(xi, sigma, derivative=True)
    e = 1e-6
    fd = (W.simple_wave(xi + e, sigma) - W.simple_wave(xi - e, sigma)) / (2 * e)
    np.testing.assert_allclose(dw, fd, rtol=1e-6, atol=1e-8)


def test_the_driven_wave_solves_its_characteristics_and_is_fubini_to_first_order_in_mach():
    """The boundary's simple wave: every point's emission time solves x = X_e(τ) + (c0 + β u)(t − τ);
    at a vanishing amplitude it is the linear wave (to its distortion σ = x/x̄); Fubini's series in retarded time differs from
    it by a first-order term in the Mach number (halving u0 at the same σ halves the difference)."""
    c0, om, beta = 340.0, 50.0, 1.2
    x = np.linspace(0.0, 120.0, 241)
    t = 0.4
    u0 = 15.0
    u, tau, ok = W.driven_wave(x, t, u0, om, c0, beta)
    xe = u0 / om * (1 - np.cos(om * tau))
    assert ok[1:].all() and not ok[0]                                  # x = 0 lies behind the moved edge
    pos = xe + (c0 + beta * u) * (t - tau)
    assert np.max(np.abs(pos - x)[(x < c0 * t) & ok]) < 1e-9
    tiny, _, _ = W.driven_wave(x, t, 1e-4, om, c0, beta)
    lin = np.where(x < c0 * t, 1e-4 * np.sin(om * (t - x / c0)), 0.0)
    assert np.max(np.abs(tiny - lin)) / 1e-4 < 2 * x[-1] * beta * om * 1e-4 / c0**2     # 2 sigma at the end
    diffs = []
    for amp, xmax in ((3.75, 240.0), (1.875, 480.0)):                 # the same sigma range, x/x_bar <= 0.38
        xs = np.linspace(1.0, xmax, 300)
        ts = xmax / c0 + 2 * np.pi / om
        ue, _, _ = W.driven_wave(xs, ts, amp, om, c0, beta)
        diffs.append(np.max(np.abs(W.fubini_retarded(xs, ts, amp, om, c0, beta) - ue)) / amp)
    assert 1.9 < diffs[0] / diffs[1] < 2.1                            # 2.04 (at 15 and 7.5 m/s: 1.62)
    with pytest.raises(ValueError, match="x_bar"):
        W.fubini_retarded(np.array([1e4]), 40.0, u0, om, c0, beta)


def test_harmonic_magnitudes_ignore_the_phase_and_the_invariant_inverts_the_state():
    th = np.linspace(0, 2 * np.pi, 300, endpoint=False)
    for shift in (0.0, 0.7, 2.0):
        w = 0.6 * np.sin(th + shift) + 0.25 * np.cos(2 * (th + shift)) + 0.05 * np.sin(3 * (th + shift))
        assert np.max(np.abs(W.harmonic_magnitudes(th, w, 4) - [0.6, 0.25, 0.05, 0.0])) < 1e-13
    u = np.linspace(-30, 30, 13)
    for eos in ("isentropic", "linear"):
        rho, _ = W.riemann_invariant_state(u, eos, 343.0, 1.2, 1.4, 101325.0)
        assert np.max(np.abs(W.riemann_part(rho, eos, 343.0, 1.2, 1.4) - u)) < 1e-11
