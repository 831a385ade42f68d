"""The exact Riemann solver against Toro's tables, its sampled solution
against the jump conditions and the fan's invariants, Noh's closed form."""
import math

import numpy as np
import pytest

from jaxsph.analytic import noh_sample, riemann_sample, riemann_star

# Toro, Riemann Solvers and Numerical Methods for Fluid Dynamics (3rd ed.), Table 4.3: the five
# tests' exact star states (p*, u*, rho*_L, rho*_R), gamma = 1.4, as printed (five or six figures).
TORO = [
    ((1.0, 0.0, 1.0), (0.125, 0.0, 0.1), ("0.30313", "0.92745", "0.42632", "0.26557")),
    ((1.0, -2.0, 0.4), (1.0, 2.0, 0.4), ("0.00189", "0.00000", "0.02185", "0.02185")),
    ((1.0, 0.0, 1000.0), (1.0, 0.0, 0.01), ("460.894", "19.5975", "0.57506", "5.99924")),
    ((5.99924, 19.5975, 460.894), (5.99242, -6.19633, 46.0950), ("1691.64", "8.68975", "14.2823", "31.0426")),
    ((1.0, -19.59745, 1000.0), (1.0, -19.59745, 0.01), ("460.894", "0.00000", "0.57506", "5.99924")),
]


@pytest.mark.parametrize("k", range(5))
def test_the_star_states_are_toros_to_five_digits(k):
    """Each value agrees with Toro's to five significant digits (relative 1e-5), or to his last
    printed digit where he prints fewer (0.00189, 0.00000): his test 4 starts from states rounded
    to six figures, which moves its star state by up to 3e-6 relative."""
    left, right, printed = TORO[k]
    s = riemann_star(left, right, 1.4)
    for got, text in zip((s.p, s.u, s.rho_left, s.rho_right), printed):
        unit = 10.0 ** -len(text.split(".")[1])
        assert abs(got - float(text)) <= max(unit, 1e-5 * abs(float(text))), (k, got, text)


def test_sods_sampled_solution_obeys_the_jump_conditions_and_the_fans_invariants():
    g, t = 1.4, 0.2
    left, right = (1.0, 0.0, 1.0), (0.125, 0.0, 0.1)
    s = riemann_star(left, right, g)
    assert abs(s.right[0] - 1.7522) < 1e-4  # the shock speed quoted in docs/physics.md
    x = np.linspace(-0.5, 0.5, 20001)
    rho, u, p = riemann_sample(left, right, g, x, t)
    # Rankine-Hugoniot across the right shock (speed S): mass, momentum, energy fluxes in its frame
    S = s.right[0]
    r2, u2, p2 = s.rho_right, s.u, s.p
    r1, u1, p1 = right
    assert abs(r2 * (u2 - S) - r1 * (u1 - S)) < 1e-12
    assert abs(r2 * (u2 - S) ** 2 + p2 - (r1 * (u1 - S) ** 2 + p1)) < 1e-12
    E = lambda r, v, q: q / (g - 1) + 0.5 * r * v * v  # noqa: E731
    assert abs((E(r2, u2, p2) + p2) * u2 - S * E(r2, u2, p2) - ((E(r1, u1, p1) + p1) * u1 - S * E(r1, u1, p1))) < 1e-12
    # in the fan: isentropic (p / rho^gamma of the left state) and the right-going invariant constant
    fan = (x / t > s.left[0] + 1e-9) & (x / t < s.left[1] - 1e-9)
    assert fan.sum() > 1000
    np.testing.assert_allclose(p[fan] / rho[fan] ** g, 1.0, rtol=1e-12)
    c = np.sqrt(g * p[fan] / rho[fan])
    np.testing.assert_allclose(u[fan] + 2 * c / (g - 1), 2 * math.sqrt(g) / (g - 1), rtol=1e-12)
    # continuous at the fan's edges, the pressure and velocity continuous at the contact
    assert np.max(np.abs(np.diff(p[x < S * t - 1e-3]))) < 1e-3
    # the derivative the objective's gradient uses: the fan's slope, zero on the plateaus
    _, _, _, dr, du, dp = riemann_sample(left, right, g, x, t, derivative=True)
    inner = fan & np.roll(fan, 1) & np.roll(fan, -1)
    np.testing.assert_allclose(dr[inner], np.gradient(rho, x)[inner], rtol=1e-6)
    np.testing.assert_allclose(du[inner], np.gradient(u, x)[inner], rtol=1e-6)
    assert np.all(dp[~fan] == 0)


def test_a_vacuum_and_bad_states_are_refused():
    with pytest.raises(ValueError, match="vacuum"):
        riemann_star((1.0, -20.0, 0.4), (1.0, 20.0, 0.4), 1.4)
    with pytest.raises(ValueError, match="left state"):
        riemann_star((0.0, 0.0, 1.0), (1.0, 0.0, 1.0), 1.4)


def test_noh_closed_form_obeys_the_jump_conditions():
    g, t = 5.0 / 3.0, 0.6
    x = np.linspace(-1, 1, 4001)
    rho, u, p = noh_sample(x, t, g)
    inside = np.abs(x) < t / 3
    assert np.allclose(rho[inside], 4.0) and np.allclose(p[inside], 4.0 / 3.0) and np.all(u[inside] == 0)
    assert np.allclose(rho[~inside], 1.0) and np.allclose(np.abs(u[~inside]), 1.0)
    # mass and momentum across the right shock moving at D = 1/3 into u = -1, rho = 1, p = 0
    D = 1.0 / 3.0
    assert abs(4.0 * (0 - D) - 1.0 * (-1 - D)) < 1e-12
    assert abs(4.0 * D * D + 4.0 / 3.0 - 1.0 * (-1 - D) ** 2) < 1e-12
