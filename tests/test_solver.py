"""The solver against physics: presets vs theory, convergence orders, fixed vs
moving, float32 vs float64, the two pair paths, no recompilation."""
import dataclasses
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxsph as js
from jaxsph.metrics import acoustic_energy, evaluate, fitted_order
from jaxsph.scene import convergence_pulse
from jaxsph.solver import compiled


@pytest.fixture(scope="module")
def prop_runs():
    return {mv: js.simulate(js.propagation(moving=mv)) for mv in (False, True)}


@pytest.fixture(scope="module")
def interf_run():
    return js.simulate(js.interference())


# Bounds: measured eps_pre (liu, C = 0.04, float64) is 1.71e-4 (fixed) and
# 1.91e-4 (moving) on propagation, 3.19e-4 on interference.  A convergence run
# (README, "Convergence") shows this error is the cubic kernel's at
# h/dx = 3.25 plus the front's smearing; the bounds allow 15% above it.
def test_propagation_against_theory(prop_runs):
    for mv, bound in ((False, 1.97e-4), (True, 2.2e-4)):
        sc = js.propagation(moving=mv)
        e = evaluate(sc, prop_runs[mv])
        assert 1e-5 < e["eps_pre"] < bound, e
        assert e["linf"] < 0.05, e  # under 5% of P = 50 Pa
        assert e["n_error"] == 2250  # sites 0..2250 in [0, 90] m; the one at 0 m is the strip's


def test_interference_against_theory(interf_run):
    sc = js.interference()
    e = evaluate(sc, interf_run)
    assert 1e-5 < e["eps_pre"] < 3.7e-4, e
    # P = 20 Pa is the amplitude difference; the field peaks at 40 Pa; the
    # largest error sits at the two fronts: under 10% of P (5% of the peak)
    assert e["linf"] < 0.10, e
    # snapshots at whole-step times, the last one equal to the final field
    st = np.asarray(interf_run.snapshot_times)
    np.testing.assert_allclose(st, np.round(np.array(sc.snapshots) / sc.dt) * sc.dt, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(np.asarray(interf_run.snapshots.p[-1]), np.asarray(interf_run.final.p))
    # at t = 0 the field region is quiescent
    from jaxsph.metrics import scene_error_mask

    assert float(jnp.max(jnp.abs(interf_run.snapshots.p[0][scene_error_mask(sc)]))) == 0.0


def test_fixed_and_moving_agree(prop_runs):
    # measured: max |p_fixed - p_moving| = 0.84% of P at 0.25 s
    d = float(jnp.max(jnp.abs(prop_runs[False].final.p - prop_runs[True].final.p))) / 50.0
    assert 1e-4 < d < 0.012
    assert float(prop_runs[True].max_displacement) > 1e-3  # particles really moved (mm)
    assert float(prop_runs[False].max_displacement) == 0.0


def test_float32_agrees_with_float64(prop_runs):
    sc32 = js.propagation(dtype="float32")
    r32 = js.simulate(sc32)
    assert r32.final.p.dtype == jnp.float32
    # measured: max |p32 - p64| = 1.2e-5 P; eps_pre agrees to 4.1e-5 relative
    d = float(jnp.max(jnp.abs(r32.final.p.astype(jnp.float64) - prop_runs[True].final.p))) / 50.0
    assert d < 1e-4
    e32, e64 = evaluate(sc32, r32)["eps_pre"], evaluate(js.propagation(), prop_runs[True])["eps_pre"]
    assert abs(e32 / e64 - 1) < 5e-4  # three significant digits and more


_pulse = convergence_pulse


def _order(kernel, ratio, dxs=(0.04, 0.02, 0.01)):
    rms = [evaluate(sc, js.simulate(sc))["rms"] for sc in (_pulse(kernel=kernel, dx=dx, h=ratio * dx) for dx in dxs)]
    return fitted_order(dxs, rms), rms


@pytest.mark.parametrize("kernel,ratio", [("quintic", 3.25), ("cubic", 3.0)])
def test_spatial_convergence_order(kernel, ratio):
    # RMS error of a right-going 0.5 Pa pulse at fixed h/dx; measured order 1.99 (quintic) and 1.99 (cubic)
    order, rms = _order(kernel, ratio)
    assert 1.85 < order < 2.3, (order, rms)


def test_cubic_at_non_integer_ratio_does_not_converge():
    # at h/dx = 3.25 the cubic's lattice sums miss the derivative; from dx = 0.02 to 0.01
    # the RMS error stops falling (measured 9.2e-4 -> 1.05e-3 Pa)
    _, rms = _order("cubic", 3.25, dxs=(0.02, 0.01))
    assert rms[1] > 0.7 * rms[0], rms


@pytest.mark.parametrize("integrator", ["liu", "symplectic"])
@pytest.mark.parametrize("moving", [False, True])
def test_time_self_convergence_second_order(integrator, moving):
    ps = [np.asarray(js.simulate(_pulse(pulse=js.Pulse(10.0, 3.0, 50.0, 1), integrator=integrator, courant=c,
                                        moving=moving)).final.p) for c in (0.4, 0.2, 0.1)]
    e1 = np.sqrt(np.mean((ps[0] - ps[1]) ** 2))
    e2 = np.sqrt(np.mean((ps[1] - ps[2]) ** 2))
    assert 1.9 < np.log2(e1 / e2) < 2.1  # measured 2.02 (liu), 2.00 (symplectic)


@pytest.mark.parametrize("moving", [False, True])
@pytest.mark.parametrize("integrator", ["liu", "symplectic"])
def test_lattice_fast_path_equals_general_pairs(moving, integrator):
    for periodic in (True, False):
        if periodic:
            sc = js.pulse(domain=(0.0, 6.0), pulse=js.Pulse(3.0, 1.0, 50.0, 0), end_time=0.004, moving=moving,
                          integrator=integrator, alpha=0.3, beta=1.0)
        else:
            sc = js.propagation(domain=(-2.0, 4.0), sources=(js.Source(-2.0, 0.0, 50.0, 300.0, 1),),
                                error_region=(0.0, 4.0), end_time=0.01, moving=moving, integrator=integrator,
                                alpha=0.3, beta=1.0)
        a = js.simulate(sc)
        b = js.simulate(sc.replace(pair_path="general"))
        for fa, fb in zip(a.final, b.final):
            np.testing.assert_allclose(np.asarray(fa), np.asarray(fb), rtol=1e-11, atol=1e-13 * float(jnp.max(jnp.abs(fa)) + 1e-300))


def test_energy_bounded_without_viscosity():
    sc = js.pulse(moving=False, end_time=0.05)
    r = js.simulate(sc)
    from jaxsph.analytic import initial_fields
    from jaxsph.pairs import make_lattice

    x0 = make_lattice(sc).x0
    p0, _ = initial_fields(sc, jnp.asarray(x0[:, 0]))
    e0 = float(acoustic_energy(p0, jnp.zeros_like(jnp.asarray(x0)), sc))
    e1 = float(acoustic_energy(r.final.p, r.final.u, sc))
    assert abs(e1 / e0 - 1) < 2e-3  # the split pulse keeps its energy (measured in the README)


def test_viscosity_dissipates_energy():
    sc = js.pulse(moving=False, end_time=0.05)
    e = [evaluate(s, js.simulate(s))["energy"] for s in (sc, sc.replace(viscosity="monaghan", alpha=1.0))]
    assert e[1] < e[0]


def test_second_run_with_other_alpha_beta_does_not_recompile():
    sc = js.pulse(alpha=0.01, beta=0.5, end_time=0.005)
    js.simulate(sc)
    fn = compiled(sc).fn
    n0 = fn._cache_size()
    r1 = js.simulate(sc, alpha=0.2, beta=1.5)
    r2 = js.simulate(sc.replace(alpha=0.3))  # other defaults: same static key
    js.simulate(sc, dt=sc.dt * 0.9)
    assert fn._cache_size() == n0 == 1
    assert not np.allclose(np.asarray(r1.final.p), np.asarray(r2.final.p))


def test_a_run_and_its_errors_compile_two_programs(caplog):
    # op by op, the theory and the norms compiled some forty small programs (about 1 s) for every
    # new particle count; the run is one program and its evaluation (errors, energy) one more
    import logging

    sc = js.Scene(domain=((0.0, 4.2), (0.0, 4.2)), periodic=True, dx=0.2, h=0.4, end_time=0.003,
                  mode=js.StandingMode((2, 1), 1.0))  # 21 x 21 sites: a count no other test uses
    small = js.pulse(end_time=0.001)
    evaluate(small, js.simulate(small))  # what a process compiles once (its scalars' conversions)
    jax.config.update("jax_log_compiles", True)
    try:
        with caplog.at_level(logging.WARNING, logger="jax"):
            e = evaluate(sc, js.simulate(sc))
    finally:
        jax.config.update("jax_log_compiles", False)
    compiles = [r.getMessage().split(" of ")[1].split(" in ")[0] for r in caplog.records
                if "Finished XLA compilation" in r.getMessage()]
    # the run, its evaluation and (once per kernel, h/dx and dimension) the stability analysis' kernel
    assert {"jit(f)", "jit(run)"} <= set(compiles) <= {"jit(<lambda>)", "jit(f)", "jit(run)"}, compiles
    assert len(compiles) <= 3, compiles
    # the compiled evaluation gives the norms of the arrays themselves
    r = js.simulate(sc)
    p, x = np.asarray(r.final.p), np.asarray(r.final.x)
    th = np.asarray(js.theory_pressure(sc, x, float(r.t)))
    assert e["rms"] == pytest.approx(float(np.sqrt(np.mean((p - th) ** 2))), rel=1e-12)
    assert e["eps_pre"] == pytest.approx(float(np.sqrt(np.sum(((p - th) / sc.error_P) ** 2)) / p.size), rel=1e-12)


def test_building_a_program_traces_its_pair_sums_as_few_times_as_it_needs(monkeypatch):
    # a storing conditional traced its branch twice (once more for the zeros' shapes) and one free
    # parameter went through a vmap of jvp: the forward run traced the rates twice, the gradient
    # five to six times; now once for the run, and three times for the gradient (the primal, the
    # primal again in the storing conditional's jvp rule, its tangent), with the same numbers
    from jaxsph.gradients import _forward, _vg, gradient_tuning
    from jaxsph.solver import api, default_effects, default_tuning, make_run, static_key

    calls = [0]
    make_rates = api.make_rates

    def counting(*a, **kw):
        R = make_rates(*a, **kw)

        def rates(*ra, **rkw):
            calls[0] += 1
            return R.rates(*ra, **rkw)

        return R._replace(rates=rates)

    monkeypatch.setattr(api, "make_rates", counting)
    sc = js.propagation(alpha=0.03, beta=0.5, end_time=0.002, moving=False)
    key = static_key(sc)
    jax.jit(make_run(key, default_effects(key), default_tuning(key))).trace(js.default_params(sc))
    assert calls[0] == 1
    # on XLA:CPU the gradient computes its rates inside a storing conditional with its own jvp rule;
    # without that device (Tuning.plain(), a GPU's default) the scan's jvp re-reads the jaxpr: once
    in_branch = gradient_tuning(key, "forward").in_branch
    th = jnp.asarray([0.03, 0.5])
    for free in (("alpha",), ("alpha", "beta")):
        calls[0] = 0
        _vg.__wrapped__(key, free, "forward", None, None, True).trace(th[: len(free)], th)
        assert calls[0] == (3 if in_branch else 1), free

    # one parameter by a plain jvp: the numbers of the vmap of jvp it replaced
    def f(z):
        return jnp.sum(jnp.sin(z * jnp.arange(1.0, 4.0)) ** 2), z[0] ** 3

    v, g, aux = _forward(f, jnp.array([0.7]))
    vv, gv, auxv = jax.vmap(lambda t: jax.jvp(f, (jnp.array([0.7]),), (t,), has_aux=True))(jnp.eye(1))
    assert g.shape == (1,) and float(v) == float(vv[0]) and float(g[0]) == float(gv[0]) and float(aux) == float(auxv[0])
    fd = (f(jnp.array([0.7 + 1e-6]))[0] - f(jnp.array([0.7 - 1e-6]))[0]) / 2e-6
    assert float(g[0]) == pytest.approx(float(fd), rel=1e-7)


def test_alpha_beta_are_traced_and_differentiable():
    sc = js.pulse(alpha=0.05, beta=0.5, end_time=0.003, moving=False)
    run = js.make_run(sc)
    p = js.default_params(sc)

    @jax.jit
    def loss(a):
        return jnp.sum(run(p._replace(alpha=a)).final.p ** 2)

    g = jax.jit(jax.grad(loss))(p.alpha)
    h = 1e-4
    fd = (loss(p.alpha + h) - loss(p.alpha - h)) / (2 * h)
    assert float(g) == pytest.approx(float(fd), rel=1e-5)


def test_source_drive_p_alone_rings_more():
    # setting p alone lets the strip's velocity evolve by SPH: its edge rings, the error grows
    a_sc = js.propagation(end_time=0.1, moving=False)
    b_sc = a_sc.replace(source_drive="p")
    a, b = evaluate(a_sc, js.simulate(a_sc)), evaluate(b_sc, js.simulate(b_sc))
    # measured with fixed particles over 0.1 s: eps_pre 6.12e-5 (p and u) against 6.29e-5 (p alone)
    assert np.isfinite(b["eps_pre"]) and 1.01 < b["eps_pre"] / a["eps_pre"] < 1.2, (a, b)


def test_moving_particles_leaving_their_pairs_are_reported():
    # with p-only driving the strip's free end at -10 m is pushed out by its one-sided
    # pressure sum and its particles travel far beyond the pair skin
    sc = js.propagation(end_time=0.1, source_drive="p")
    with pytest.raises(js.SimulationError, match="left the validity of their fixed pairs"):
        js.simulate(sc)


def test_progress_callback_reports_to_the_end():
    seen = []
    sc = js.pulse(end_time=0.005)
    js.simulate(sc, progress=lambda d, n: seen.append((d, n)))
    assert seen and seen[-1] == (sc.n_steps, sc.n_steps)
    assert [d for d, _ in seen] == sorted(d for d, _ in seen)
    # the same numbers as without progress
    np.testing.assert_array_equal(np.asarray(js.simulate(sc).final.p), np.asarray(js.simulate(sc, progress=lambda d, n: None).final.p))


def test_unstable_run_is_reported_not_returned_as_nan():
    sc = js.pulse(courant=3.0, end_time=0.02, moving=False)
    with pytest.raises(js.SimulationError, match="unstable at step"):
        js.simulate(sc)
    r = js.simulate(sc, check=False)
    assert 0 < int(r.first_bad_step) <= sc.n_steps


def test_float64_without_x64_is_a_clear_error():
    code = "import jaxsph as js\ntry:\n    js.simulate(js.pulse())\nexcept RuntimeError as e:\n    print(e)\n"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env={"JAX_ENABLE_X64": "0", "PATH": ""})
    assert "jax_enable_x64" in out.stdout, out.stderr


@pytest.mark.parametrize("moving", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_plane_wave_in_2d_through_the_general_pair_path(moving):
    # the same right-going pulse on a periodic 2D lattice (uniform in y): the 2D kernels and pairs
    sc2 = js.pulse(domain=((0.0, 6.0), (0.0, 0.6)), pulse=js.Pulse(3.0, 1.0, 0.5, 1), error_P=0.5,
                   end_time=0.004, moving=moving)
    assert sc2.dim == 2
    r = js.simulate(sc2)
    p = np.asarray(r.final.p).reshape(150, 15)
    assert np.max(np.abs(p - p[:, :1])) < 1e-9 * np.max(np.abs(p))  # uniform in y
    e2 = evaluate(sc2, r)
    e1 = evaluate(js.pulse(domain=(0.0, 6.0), pulse=js.Pulse(3.0, 1.0, 0.5, 1), error_P=0.5, end_time=0.004,
                           moving=moving), js.simulate(js.pulse(domain=(0.0, 6.0), pulse=js.Pulse(3.0, 1.0, 0.5, 1),
                                                                error_P=0.5, end_time=0.004, moving=moving)))
    # a narrow pulse (0.4 m wide, 3 h): both runs miss it by ~21% in L2; the 2D kernels and pairs
    # give the 1D error to within 4% (measured RMS 0.0296 Pa in 2D, 0.0306 Pa in 1D)
    assert e2["l2_rel"] < 0.25 and 0.9 < e2["rms"] / e1["rms"] < 1.0, (e2, e1)


@pytest.mark.parametrize("dim", [1, pytest.param(2, marks=pytest.mark.slow)])
def test_dense_source_drive_equals_the_splice(dim):
    # two strips, one at each end, driving opposite ways: the whole-field select
    # (small scenes) and the per-strip splice (beyond Tuning.dense_drive_max)
    from jaxsph.solver import default_params, default_tuning, make_run

    dom = (-2.0, 4.0) if dim == 1 else ((-2.0, 4.0), (0.0, 0.8))
    sc = js.propagation(domain=dom, sources=(js.Source(-2.0, -1.0, 50.0, 300.0, 1), js.Source(3.0, 4.0, 30.0, 200.0, -1)),
                        error_region=(-1.0, 3.0), end_time=0.004, moving=True, alpha=0.3, beta=1.0,
                        pair_path="auto" if dim == 1 else "general")
    p = default_params(sc)
    a = jax.jit(make_run(sc))(p)
    b = jax.jit(make_run(sc, tuning=default_tuning(sc).replace(dense_drive_max=0)))(p)
    assert float(jnp.max(jnp.abs(a.final.p))) > 1.0  # both waves have entered
    for fa, fb in zip(a.final, b.final):
        np.testing.assert_allclose(np.asarray(fa), np.asarray(fb), rtol=1e-12, atol=1e-14 * float(jnp.max(jnp.abs(fa)) + 1e-300))
    # a traced frequency factor (Params.omega_scale) in either form is the scene whose sources run 1.3x faster
    fast = sc.replace(sources=tuple(dataclasses.replace(s, omega=1.3 * s.omega) for s in sc.sources))
    ref = jax.jit(make_run(fast))(default_params(fast))
    for tuning in (default_tuning(sc), default_tuning(sc).replace(dense_drive_max=0)):
        c = jax.jit(make_run(sc, tuning=tuning))(p._replace(omega_scale=jnp.asarray(1.3)))
        for fr, fc in zip(ref.final, c.final):
            np.testing.assert_allclose(np.asarray(fc), np.asarray(fr), rtol=1e-10,
                                       atol=1e-12 * float(jnp.max(jnp.abs(fr)) + 1e-300))


@pytest.mark.slow
def test_the_verification_pages_other_preset_numbers(prop_runs, interf_run):
    """docs/verification.md: the viscous propagation row, fixed against moving and float32
    against float64 on interference (full presets)."""
    sc = js.propagation(alpha=0.05, beta=0.5)
    e = evaluate(sc, js.simulate(sc))
    assert 1.88e-4 * 0.85 < e["eps_pre"] < 1.88e-4 * 1.15 and e["linf"] < 0.055, e  # measured 1.88e-4, 0.050
    fixed = js.simulate(js.interference(moving=False))
    d = float(jnp.max(jnp.abs(fixed.final.p - interf_run.final.p))) / 20.0
    assert 1e-4 < d < 0.012, d  # measured 0.9% of P
    sc32 = js.interference(dtype="float32")
    e32 = evaluate(sc32, js.simulate(sc32))["eps_pre"]
    e64 = evaluate(js.interference(), interf_run)["eps_pre"]
    assert abs(e32 / e64 - 1) < 5e-5, (e32, e64)  # measured 7e-6


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(js.PRESETS))
def test_every_preset_under_plain_tuning_equals_the_tuned_run(name):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        base = js.PRESETS[name]()
        sc = js.PRESETS[name](end_time=base.end_time / 20)
    a = js.simulate(sc)
    b = js.simulate(sc, tuning=js.Tuning.plain())
    scale = float(jnp.max(jnp.abs(a.final.p)))
    assert scale > 0
    np.testing.assert_allclose(np.asarray(b.final.p), np.asarray(a.final.p), rtol=0, atol=1e-12 * scale)
