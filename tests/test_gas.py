"""The compressible gas (docs/physics.md §9): shock tubes against their exact
solutions, conservation, pairs that follow the particles and say when they
cannot, what a scene declares is what is compiled, gradients through a shock."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxsph import SimulationError, gas
from jaxsph.gas.calibrate import TV_WEIGHT, _objective_fn, shock_objective

SMALL = dict(n_left=160, n_right=20)  # Sod, equal mass, 180 particles


def _errors(scene):
    res = gas.simulate(scene)
    return res, {k: float(v) for k, v in gas.errors(scene, res).items()}


@pytest.fixture(scope="module")
def sod_small():
    sc = gas.sod(**SMALL)
    return (sc, *_errors(sc))


def test_sod_converges_to_the_exact_solution(sod_small):
    """L1(ρ) falls with the particle count (a shock tube converges at first order at best: the
    shock and the contact are a few h wide); the star plateau's pressure is the exact p*."""
    sc, res, e1 = sod_small
    sc2 = sc.replace(n_left=320, n_right=40)
    _, e2 = _errors(sc2)
    order = np.log2(e1["l1_rho"] / e2["l1_rho"])
    assert 0.6 < order < 1.5, (e1["l1_rho"], e2["l1_rho"], order)
    x, p = np.asarray(res.x), np.asarray(res.p)
    plateau = (x > 0.0) & (x < 0.1)  # between the contact (0.186 at t 0.2)... left of it, right of the fan's tail
    star = gas.exact(sc, x[plateau], sc.t_end)[2]
    assert np.allclose(star, 0.30313, atol=1e-5)
    assert abs(np.median(p[plateau]) / 0.30313 - 1) < 0.02


def test_mass_momentum_and_energy_follow_the_physics(sod_small):
    """Mass is exact; the tube's momentum grows by the end pressures' push, (p_L - p_R) t,
    as the exact solution's does; the total energy is conserved to the integrator's order:
    its drift falls by 2.9 when Δt halves (measured; order 1.5, the viscosity
    reading the predicted velocity), asserted between 2 and 6."""
    sc, res, _ = sod_small
    pt = gas.particles(sc)
    m = pt.m
    momentum = float(np.sum(m * np.asarray(res.u)))
    assert abs(momentum - 0.9 * sc.t_end) < 2e-3 * 0.9 * sc.t_end

    def drift(scene):
        r = gas.simulate(scene)
        e0 = np.sum(m * pt.p / ((scene.gamma - 1) * pt.rho))
        e1 = np.sum(m * (np.asarray(r.e) + 0.5 * np.asarray(r.u) ** 2))
        return abs(e1 - e0) / e0

    d1, d2 = drift(sc.replace(courant=0.4)), drift(sc.replace(courant=0.2))
    assert 1e-12 < d2 < d1
    assert 2.0 < d1 / d2 < 6.0, (d1, d2)


def test_a_wider_window_gives_the_same_numbers():
    sc = gas.sod(**SMALL)
    a = gas.simulate(sc)
    b = gas.simulate(sc.replace(window=sc.n_window + 7, buffer=sc.n_buffer))  # the same particles
    # the far rows hold more offsets, so the sums run in another order: round-off, 1e-13 measured
    for f in ("x", "u", "rho", "p", "e"):
        np.testing.assert_allclose(np.asarray(getattr(b, f)), np.asarray(getattr(a, f)), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("density", ["continuity", "summation"])
def test_near_and_far_rows_give_the_whole_window_s_numbers(density):
    """The split pairs (every particle's near offsets, far rows for the few beside a jump) sum
    exactly the pairs of the whole window: the same run to round-off, the sums' order changed at
    each of the run's steps (1e-14 a step allowed; measured 2.6e-12 after 468 steps of the
    continuity density, 5e-13 with summation).  A run this short defaults to the whole window
    (FAR_ROWS_FROM): near=4 asks for the rows."""
    sc = gas.sod(**SMALL, density=density, near=4)
    assert sc.n_near < sc.n_window and sc.n_far_capacity > 0
    a = gas.simulate(sc)
    b = gas.simulate(sc.replace(near=sc.n_window))
    assert sc.replace(near=sc.n_window).n_far_capacity == 0
    assert 0 < int(a.max_far) <= sc.n_far_capacity and int(b.max_far) == 0
    tol = 1e-14 * sc.n_steps
    for f in ("x", "u", "rho", "p", "e"):
        np.testing.assert_allclose(np.asarray(getattr(a, f)), np.asarray(getattr(b, f)), rtol=tol, atol=tol)


def test_the_rows_hold_every_pair_inside_a_support():
    """Against all N² pairs by brute force: the near and far rows hold each directed pair with
    r < R max(h_i, h_j) once (at the contact of Sod at t = 0, and a scene half-way through)."""
    from jaxsph.gas.neighbours import SKIN, neighbours, pairs_inside
    from jaxsph.gas.particles import particles

    sc = gas.sod(**SMALL, near=4)
    pt = particles(sc)
    rng = np.random.default_rng(3)
    for x, h in ((pt.x, pt.h), (pt.x + 0.2 * rng.uniform(-1, 1, pt.x.size) * pt.h / sc.eta, pt.h * rng.uniform(0.8, 1.25, pt.x.size))):
        x = np.sort(x)
        nb = neighbours(jnp.asarray(x), jnp.asarray(h), sc.n_window, sc.n_near, sc.n_far_capacity, 2.0 * SKIN)
        j, v, own = np.asarray(nb.j), np.asarray(nb.valid), np.asarray(nb.owner)
        i = np.broadcast_to(own[:, None], j.shape)
        r = np.abs(x[i] - x[j])
        inside = v & (r < 2.0 * np.maximum(h[i], h[j]))
        got = sorted(zip(i[inside].tolist(), j[inside].tolist()))
        d = np.abs(x[:, None] - x[None, :])
        ii, jj = np.nonzero((d < 2.0 * np.maximum(h[:, None], h[None, :])) & ~np.eye(x.size, dtype=bool))
        assert got == sorted(zip(ii.tolist(), jj.tolist()))
        assert pairs_inside(x, h, 2.0) == ii.size // 2
        assert int(nb.n_far) <= sc.n_far_capacity


def test_far_rows_too_few_are_reported():
    sc = gas.sod(**SMALL, near=4, far_capacity=4)
    with pytest.raises(SimulationError, match=r"step 1 .*far rows hold.*\((\d+) particles at once; the far rows hold 4\)"):
        gas.simulate(sc)


def test_an_h_grown_past_the_skin_is_named():
    """The far rows are selected with R max(h_i, h_j) times the skin at the h an evaluation
    starts from; an h grown past it (as only the summation's Newton steps can) is named, and
    the selection with the grown h indeed needs a far row the start's did not have."""
    from jaxsph.gas.neighbours import SKIN, far_need, neighbours, skin_exceeded

    x = jnp.arange(40.0)
    h = jnp.ones(40)
    nb = neighbours(x, h, 10, 4, 8, 2.0 * SKIN)
    assert int(nb.n_far) == 0 and not bool(jnp.any(skin_exceeded(h, h * SKIN, nb)))
    grown = h.at[20].set(3.0)                     # support 6: offsets 5 of particle 20 are inside it
    assert np.nonzero(np.asarray(skin_exceeded(h, grown, nb)))[0].tolist() == [20]
    assert set(np.nonzero(np.asarray(far_need(x, grown, 4, 10, 2.0)))[0].tolist()) == {15, 20, 25}
    assert not bool(jnp.any(skin_exceeded(h, grown, neighbours(x, h, 10))))  # the whole window holds them

def test_a_compression_beyond_the_window_is_reported_with_its_step():
    """Noh with fixed h compresses its gas 4x: a window of 6 (enough for the streams, 2.4
    spacings) is overrun as the shocked gas gathers, and the run says when."""
    sc = gas.noh(n_left=60, n_right=60, h="fixed", window=6)
    with pytest.raises(SimulationError, match=r"step (\d+) .*left the pair window") as e:
        gas.simulate(sc)
    step = int(str(e.value).split("step ")[1].split()[0])
    assert 0 < step < sc.n_steps


def test_noh_without_beta_interpenetrates_and_says_so():
    """With fixed h (each stream's h its spacing's, the standard hard case) the streams pass
    through each other within a few steps when β_Π = 0, and the run names the particles at
    the plane where they meet; with β_Π = 2 the same scene runs."""
    sc = gas.noh(n_left=60, n_right=60, h="fixed")
    with pytest.raises(SimulationError, match="crossed.*particles 73 and 74"):
        gas.simulate(sc.replace(beta=0.0))
    gas.simulate(sc)


def test_noh_with_the_switch_reaches_the_shocked_state():
    sc = gas.noh(n_left=100, n_right=100, switch=gas.Switch(), alpha_u=1.0)
    res = gas.simulate(sc)
    x, rho, p = (np.asarray(a) for a in (res.x, res.rho, res.p))
    shocked = (np.abs(x) > 0.06) & (np.abs(x) < 0.15)  # outside the wall-heated particles, inside the shock at 0.2
    assert abs(np.median(rho[shocked]) / 4.0 - 1) < 0.05
    assert abs(np.median(p[shocked]) / (4.0 / 3.0) - 1) < 0.05
    alpha = np.asarray(res.alpha)[gas.particles(sc).inside]
    assert alpha.min() < 0.3 < alpha.max()  # decayed where the gas is quiet, high at the shock


def test_the_strong_tube_runs_with_the_switch_to_its_star_pressure():
    sc = gas.strong_tube(n_left=100, n_right=100, switch=gas.Switch())
    res = gas.simulate(sc)
    x, p = np.asarray(res.x), np.asarray(res.p)
    star = (x > 0.62) & (x < 0.72)  # between the contact (0.735) and the fan's tail (0.333)... right of the diaphragm
    assert abs(np.median(p[star]) / 460.894 - 1) < 0.03


def _scopes(scene):
    from test_effects import _eqns  # the effects' own jaxpr walk

    jx = jax.make_jaxpr(gas.make_run(scene))(gas.default_params(scene)).jaxpr
    return {part for e in _eqns(jx) for part in str(e.source_info.name_stack).split("/")}


@pytest.mark.parametrize("change, scope", [
    (dict(switch=gas.Switch()), "switch"), (dict(alpha_u=1.0), "conductivity"),
    (dict(density="summation"), "summation"), (dict(h="adaptive"), "grad_h"),
])
def test_what_a_scene_declares_is_what_is_compiled(change, scope):
    base = gas.sod(n_left=40, n_right=5, h="fixed")
    assert scope not in _scopes(base)
    assert scope in _scopes(base.replace(**change))


def test_the_energy_equation_is_compiled_only_for_the_ideal_gas():
    ideal = gas.sod(n_left=40, n_right=5)
    iso = ideal.replace(eos=gas.Isentropic(1.4, 1.0, 1.0), exact="none", left=(1.0, 0.0, 1.0), right=(0.5, 0.0, 0.38))
    assert "energy" in _scopes(ideal) and "energy" not in _scopes(iso)
    r = gas.simulate(iso)
    assert r.e is None and np.all(np.isfinite(np.asarray(r.p)))


@pytest.mark.slow
def test_the_gradient_through_a_shock_is_central_differences():
    """d J / d(alpha, beta) through 420 steps with shocks, against central differences in
    float64: both ways of differentiating agree with them to 1e-4 relative."""
    sc = gas.sod(n_left=80, n_right=10, density="summation", t_end=0.1)
    theta = np.array([0.8, 1.5])
    f = jax.jit(lambda th: _objective_fn(sc, ("alpha", "beta"), TV_WEIGHT)(th)[0])
    fd = []
    for i in range(2):
        e = np.zeros(2)
        e[i] = 1e-5
        fd.append((float(f(jnp.asarray(theta + e))) - float(f(jnp.asarray(theta - e)))) / 2e-5)
    for mode in ("forward", "reverse"):
        v, g = shock_objective(sc, ("alpha", "beta"), mode=mode).value_and_grad(theta)
        assert abs(v - float(f(jnp.asarray(theta)))) < 1e-12 * abs(v)  # another program: round-off
        np.testing.assert_allclose(g, fd, rtol=1e-4)


def test_float32_runs_and_its_error_is_measured():
    sc = gas.sod(**SMALL)
    _, e64 = _errors(sc)
    _, e32 = _errors(sc.replace(dtype="float32"))
    assert abs(e32["l1_rho"] / e64["l1_rho"] - 1) < 0.05  # docs/physics.md: float32 against float64


@pytest.mark.parametrize("change, field", [
    (dict(eta=0.0), "eta"), (dict(n_left=0), "n_left"), (dict(h="smooth"), "h"), (dict(courant=-1), "courant"),
    (dict(x_diaphragm=2.0), "x_diaphragm"), (dict(left=(1.0, 0.0)), "left"), (dict(alpha=-1.0), "alpha"),
    (dict(switch=gas.Switch(alpha_min=2.0, alpha_max=1.0)), "switch.alpha_min"),
    (dict(eos=gas.Isentropic(), alpha_u=1.0), "alpha_u"), (dict(eos=gas.Isentropic()), "exact"),
    (dict(window=0), "window"), (dict(integrator="rk4"), "integrator"),
])
def test_bad_fields_are_refused_before_anything_runs(change, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        gas.sod(**change)


def test_a_second_call_does_not_recompile():
    sc = gas.sod(n_left=40, n_right=5)
    gas.simulate(sc)
    from jaxsph.gas.solver import _program

    prog = _program(sc)
    n = prog._cache_size()
    gas.simulate(sc, gas.default_params(sc)._replace(alpha=jnp.asarray(0.7, jnp.float64)))
    assert prog._cache_size() == n
    assert dataclasses.replace(sc) is not sc


def test_the_linear_scenes_program_has_none_of_the_gas():
    """The acoustic program is built without the gas: none of its scopes appear in it (the study's
    numbers, tests/test_reference.py, are therefore today's)."""
    import jaxsph as js
    from test_effects import _eqns

    sc = js.pulse(end_time=0.004, alpha=0.1)
    jx = jax.make_jaxpr(js.make_run(sc))(js.default_params(sc)).jaxpr
    names = {part for e in _eqns(jx) for part in str(e.source_info.name_stack).split("/")}
    assert "viscosity" in names
    assert not names & {"switch", "conductivity", "summation", "grad_h", "energy", "eos"}
