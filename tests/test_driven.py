"""The propagation scene driven loud (jaxsph.gas.driven) against the exact finite-amplitude
solution of its drive, and the study's drive, which has none, going unstable as it says."""
import jax
import numpy as np
import pytest

from jaxsph import SimulationError
from jaxsph.exact_wave import riemann_part
from jaxsph.gas.driven import check_driven, driven, driven_errors, emitted_velocity, simulate_driven, strip_state

jax.config.update("jax_enable_x64", True)


@pytest.fixture(scope="module")
def coarse():
    sc = driven(dx=0.1)
    return sc, simulate_driven(sc)


def test_sph_follows_the_finite_amplitude_solution_not_the_linear_one(coarse):
    """5 kPa (Mach 0.043), Δx 0.1 m: SPH is 6.0e-3 from the exact solution (3.1e-4 behind the
    front), the linear wave 0.117 and Fubini's first-order series 3.4e-2 from it; the second and third
    harmonics the distortion grows at the sensors (3% to 12% of the fundamental) match the
    exact solution's to 1% of their size, and Fubini's B_n = 2 J_n(nσ)/(nσ) to 3%."""
    sc, res = coarse
    e = driven_errors(sc, res)
    assert e["rms_u"] < 8e-3 and e["rms_u_behind"] < 5e-4
    assert e["rms_linear"] > 0.1 and 0.03 < e["rms_fubini"] < 0.04
    assert e["rms_u"] < e["rms_fubini"] / 3
    assert abs(e["rms_p"] - e["rms_u"]) < 0.1 * e["rms_u"]          # the pressure follows u on the simple wave
    assert [s["x"] for s in e["sensors"]] == [10.0, 20.0, 30.0, 40.0]
    for s in e["sensors"]:
        b, ex, fu = (np.array(s[k]) for k in ("harmonics", "harmonics_exact", "harmonics_fubini"))
        assert np.all(np.abs(b[:3] - ex[:3]) <= 0.01 * ex[:3] + 1e-4)
        assert np.all(np.abs(ex[1:3] - fu[1:3]) <= 0.03 * fu[1:3])
    b2 = [s["harmonics"][1] for s in e["sensors"]]
    assert np.all(np.diff(b2) > 0) and 0.11 < b2[-1] < 0.14      # grows with distance: ~sigma/2


def test_a_quieter_drive_is_closer_to_linear():
    """At 500 Pa the linear wave is ten times closer (its error scales with the amplitude),
    and SPH still meets the exact solution."""
    sc = driven(dx=0.1, amplitude=500.0)
    e = driven_errors(sc, simulate_driven(sc))
    assert 0.009 < e["rms_linear"] < 0.014 and e["rms_u_behind"] < 5e-4          # measured 1.17e-2, 2.8e-4


def test_the_study_s_drive_has_no_exact_solution_and_says_where_it_breaks():
    """The ``pu`` drive holds the strip's edge at the linear wave's p and u, which a simple wave
    cannot meet at finite amplitude: without viscosity the particles at the edge cross, and the
    run says which step."""
    sc = driven(dx=0.1, source_drive="pu", end_time=0.08)
    with pytest.raises(SimulationError, match=r"driven: the run went bad at step \d+ of \d+ .*particles crossed"):
        simulate_driven(sc)


def test_the_strip_state_and_what_its_edge_emits():
    sc = driven(dx=0.1)
    s = np.linspace(-10, 0, 11)
    u, d = (np.asarray(a) for a in strip_state(sc, s, 0.123))
    assert np.max(np.abs(riemann_part(sc.rho0 + d, "linear", sc.c0, sc.rho0) - u)) < 1e-12   # on the simple wave
    pu = sc.replace(source_drive="pu")
    u2, d2 = (np.asarray(a) for a in strip_state(pu, s, 0.123))
    assert np.max(np.abs(u2 - u)) == 0 and np.max(np.abs(d2 * sc.c0**2 - sc.rho0 * sc.c0 * u)) < 1e-9
    tau = np.linspace(0, 0.2, 50)
    ue = sc.u0 * np.sin(sc.omega * tau)
    assert np.max(np.abs(emitted_velocity(sc, tau) - ue)) == 0
    # the pu drive's edge passes on half its right-going invariant: u - u^2/(4 c0) to second order
    assert np.max(np.abs(emitted_velocity(pu, tau) - (ue - ue**2 / (4 * sc.c0)))) < sc.u0 * (sc.u0 / sc.c0) ** 2 / 5


def test_float32_carries_the_perturbation(coarse):
    sc, res = coarse
    e64 = driven_errors(sc, res)
    sc32 = sc.replace(dtype="float32")
    e32 = driven_errors(sc32, simulate_driven(sc32))
    assert abs(e32["rms_u"] - e64["rms_u"]) < 0.02 * e64["rms_u"]


@pytest.mark.parametrize("field,value,match", [
    ("amplitude", 0.0, "amplitude"), ("amplitude", 1e6, "amplitude"), ("source_drive", "p", "source_drive"),
    ("eos", "ideal", "eos"), ("strip", 0.1, "strip"), ("sensors", (95.0,), "sensors"), ("dx", -1.0, "dx"),
    ("courant", 3.0, "courant"), ("alpha", -1.0, "alpha"), ("form", "x", "form"), ("dx", 1e-5, "dx")])
def test_bad_fields_are_named(field, value, match):
    with pytest.raises(ValueError, match=match):
        check_driven(driven().__class__(**{field: value}))
