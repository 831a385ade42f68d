"""Effects: an effect that is off leaves no operation in the program (jaxpr and
HLO); recorded data grows with what is recorded; sensors measure the wave."""
import jax
import jax.numpy as jnp
import numpy as np

import jaxsph as js
from jaxsph.analytic import theory_pressure
from jaxsph.sensors import sensor_sites
from jaxsph.solver import default_params, make_model, make_run


def _eqns(jaxpr):
    for e in jaxpr.eqns:
        yield e
        for v in e.params.values():
            for sub in (v if isinstance(v, (tuple, list)) else (v,)):
                if hasattr(sub, "jaxpr") and hasattr(sub.jaxpr, "eqns"):
                    yield from _eqns(sub.jaxpr)
                elif hasattr(sub, "eqns"):
                    yield from _eqns(sub)


def _jaxpr(scene):
    return jax.make_jaxpr(make_run(scene))(default_params(scene)).jaxpr


def _scopes(scene):
    return {str(e.source_info.name_stack) for e in _eqns(_jaxpr(scene))}


def _has(scene, name):
    return any(name in s.split("/") for s in _scopes(scene))


SMALL = dict(end_time=0.004)


def test_viscosity_off_has_no_viscosity_operations():
    off = js.pulse(**SMALL)
    on0 = off.replace(viscosity="monaghan", alpha=0.0, beta=0.0)
    assert not _has(off, "viscosity") and _has(on0, "viscosity")
    n_off, n_on = (sum(1 for _ in _eqns(_jaxpr(s))) for s in (off, on0))
    assert n_on > n_off
    # two different programs, the same numbers at alpha = beta = 0
    a, b = js.simulate(off), js.simulate(on0)
    np.testing.assert_array_equal(np.asarray(a.final.p), np.asarray(b.final.p))
    # and in the compiled HLO: no op carries the viscosity scope
    hlo = lambda s: jax.jit(make_run(s)).lower(default_params(s)).compile().as_text()  # noqa: E731
    assert "/viscosity/" not in hlo(off) and "/viscosity/" in hlo(on0)


def test_fixed_particles_have_no_position_update_nor_kernel_evaluation():
    fixed, moving = js.pulse(moving=False, **SMALL), js.pulse(moving=True, **SMALL)
    for name in ("position_update", "kernel_evaluation"):
        assert not _has(fixed, name) and _has(moving, name)
    # no transcendental or polynomial kernel work per step: fixed has fewer operations
    assert sum(1 for _ in _eqns(_jaxpr(fixed))) < sum(1 for _ in _eqns(_jaxpr(moving)))


def test_sources_only_where_the_scene_has_them():
    assert not _has(js.pulse(**SMALL), "sources")
    assert _has(js.propagation(end_time=0.01), "sources")


def _scan_ys(scene):
    """Shapes of every scan's per-iteration outputs (its recorded buffers)."""
    out = []
    for e in _eqns(_jaxpr(scene)):
        if e.primitive.name == "scan":
            nc = e.params["num_carry"]
            out += [v.aval.shape for v in e.outvars[nc:]]
    return out


def test_no_buffers_without_snapshots_or_sensors():
    assert _scan_ys(js.pulse(**SMALL)) == []
    sc = js.pulse(sensors=(5.0, 10.0, 15.0), sensor_stride=10, **SMALL)
    shapes = _scan_ys(sc)
    assert shapes and all(s[-1] == 3 for s in shapes)  # records x sensors, never particles
    n = make_model(sc).lattice.n
    assert all(n not in s for s in shapes)


def test_recorded_memory_is_sensors_times_records():
    base = js.pulse(end_time=0.02, moving=False)
    sc = base.replace(sensors=(2.0, 9.0, 13.0, 17.0), sensor_stride=4)
    mem = lambda s: jax.jit(make_run(s)).lower(default_params(s)).compile().memory_analysis()  # noqa: E731
    m0, m1 = mem(base), mem(sc)
    R = sc.n_steps // 4 + 1
    extra = m1.output_size_in_bytes - m0.output_size_in_bytes
    assert 0 <= extra - (R * 4 + R) * 8 <= 64  # values + times (+ the output tuple's own entries)
    n = make_model(sc).lattice.n
    assert m1.temp_size_in_bytes - m0.temp_size_in_bytes < 4 * R * 4 * 8 + 64 * n * 8  # nothing of N x steps
    assert R * n * 8 > 10 * (m1.temp_size_in_bytes + m1.output_size_in_bytes)


def test_sensors_record_the_wave():
    sc = js.propagation(end_time=0.1, moving=False, sensors=(5.0, 20.0), sensor_stride=25)
    r = js.simulate(sc)
    p = np.asarray(r.records["sensors"])
    t = np.asarray(r.record_times)
    assert p.shape == (len(range(0, sc.n_steps + 1, 25)), 2)
    assert len(t) == p.shape[0] and np.allclose(np.diff(t), 25 * sc.dt)
    x = make_model(sc).lattice.x0[sensor_sites(sc, make_model(sc).lattice.x0), 0]
    th = np.stack([np.asarray(theory_pressure(sc, jnp.asarray(x), ti)) for ti in t])
    assert np.max(np.abs(p - th)) < 0.05 * 50.0  # within 5% of P along the whole trace
    assert np.max(np.abs(p[:, 1])) > 40.0  # the wave really passed the sensor at 20 m
    # the step-0 record is the initial state, a record at the final step equals the final field
    assert np.all(p[0] == 0.0)


def test_sensor_record_at_last_step_equals_final_field():
    sc = js.pulse(end_time=0.004, sensors=(3.0, 11.0), moving=True)
    stride = [s for s in range(2, 40) if sc.n_steps % s == 0][0]
    r = js.simulate(sc.replace(sensor_stride=stride))
    idx = sensor_sites(sc, make_model(sc).lattice.x0)
    np.testing.assert_array_equal(np.asarray(r.records["sensors"][-1]), np.asarray(r.final.p[idx]))
    # sensors do not change the numbers
    np.testing.assert_array_equal(np.asarray(r.final.p), np.asarray(js.simulate(sc.replace(sensors=())).final.p))


def test_default_effects_follow_the_scene_fields():
    assert [e.name for e in js.default_effects(js.propagation(alpha=0.1, sensors=(1.0,)))] == [
        "viscosity", "sources", "sensors"]
    assert js.default_effects(js.pulse(moving=False)) == ()
    assert set(js.effect_names(js.propagation(alpha=0.1, sensors=(1.0,)))) == {"viscosity", "sources", "sensors",
                                                                                 "motion"}
    assert js.effect_names(js.pulse(moving=False)) == ()


def test_a_different_effect_on_the_same_scene_is_a_different_program():
    """The compile cache keys on the effects: a viscosity effect swapped after
    a run gives the new program's numbers, those of a fresh make_run."""
    sc = js.pulse(alpha=0.5, beta=1.0, end_time=0.004, moving=False)
    first = js.simulate(sc)
    wide = (js.MonaghanViscosity(phi_factor=3.0),)
    swapped = js.simulate(sc, effects=wide)
    fresh = jax.jit(make_run(sc, effects=wide))(default_params(sc))
    np.testing.assert_array_equal(np.asarray(swapped.final.p), np.asarray(fresh.final.p))
    assert float(jnp.max(jnp.abs(swapped.final.p - first.final.p))) > 1e-6 * 50.0
    # and back: the default program again, unchanged
    np.testing.assert_array_equal(np.asarray(js.simulate(sc).final.p), np.asarray(first.final.p))


def test_no_effects_is_standard_sph():
    """effects=() compiles standard SPH even where the scene declares viscosity."""
    sc = js.pulse(alpha=0.5, beta=1.0, end_time=0.004, moving=False)
    a = js.simulate(sc, effects=())
    b = js.simulate(sc.replace(viscosity="off", alpha=0.0, beta=0.0))
    np.testing.assert_array_equal(np.asarray(a.final.p), np.asarray(b.final.p))
    assert not _has_effects(sc, (), "viscosity") and _has_effects(sc, None, "viscosity")


def _has_effects(scene, effects, name):
    jx = jax.make_jaxpr(make_run(scene, effects))(default_params(scene)).jaxpr
    return any(name in str(e.source_info.name_stack).split("/") for e in _eqns(jx))


def test_tuning_changes_the_program_not_the_numbers():
    """Every performance device off (Tuning.plain) gives the tuned run's
    numbers to round-off, on both integrators, fixed and moving, with sources
    and viscosity."""
    for moving in (False, True):
        for integ in ("liu", "symplectic"):
            sc = js.propagation(end_time=0.01, moving=moving, integrator=integ, alpha=0.05, beta=0.5)
            a = js.simulate(sc)
            b = js.simulate(sc, tuning=js.Tuning.plain())
            scale = float(jnp.max(jnp.abs(a.final.p)))
            assert scale > 1.0
            np.testing.assert_allclose(np.asarray(b.final.p), np.asarray(a.final.p), rtol=0, atol=1e-12 * scale)
