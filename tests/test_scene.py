"""Scene presets, validation (ValueError naming the field), TOML loading."""
import math

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import jaxsph as js
from jaxsph.pairs import make_lattice, make_pairs


def test_presets_match_the_study():
    p = js.propagation()
    assert make_lattice(p).n == 2501 and p.n_steps == 16346
    assert p.viscosity == "off" and p.moving and p.integrator == "liu" and p.kernel == "cubic"
    i = js.interference()
    assert i.error_P == 20.0 and len(i.sources) == 2 and i.snapshots[-1] == 0.15
    assert js.propagation(alpha=0.05).viscosity == "monaghan"
    assert js.propagation(alpha=0.05).beta == 0.5  # the one default beta_Pi (scene.presets.DEFAULT_BETA)
    assert hash(js.propagation()) == hash(js.propagation())


def test_source_strip_owns_sites_inside_it():
    # at dx = 0.06 the edge 70 m falls between sites: the strip owns the sites inside it
    sc = js.interference(dx=0.06)
    from jaxsph.sources import make_sources

    x0 = make_lattice(sc).x0
    src = make_sources(sc, x0).is_source
    left = x0[src, 0][x0[src, 0] > 0]
    assert left.min() >= 70.0 and left.min() - 70.0 < 0.06


def test_pairs_are_the_support():
    sc = js.propagation()
    pr = make_pairs(sc)
    assert [int(o[0]) for o in pr.offsets] == [1, 2, 3, 4, 5, 6]  # 6 * 0.04 = 0.24 <= 0.26 < 0.28
    assert pr.skin == pytest.approx(0.28 - 0.26)


BAD = [
    (dict(h=-0.1), "h"),
    (dict(h=0.0), "h"),
    (dict(dx=0.2), "dx"),
    (dict(courant=0.0), "courant"),
    (dict(courant=-1.0), "courant"),
    (dict(kernel="wendland"), "kernel"),
    (dict(integrator="rk4"), "integrator"),
    (dict(source_drive="u"), "source_drive"),
    (dict(dt_scale="c"), "dt_scale"),
    (dict(end_time=0.3), "end_time"),  # the front would be at 102 m > 90 m
    (dict(sources=(js.Source(-20.0, 0.0, 50.0, 50.0, 1),)), "sources[0]"),
    (dict(dx=float("nan")), "dx"),
    (dict(h=float("inf")), "h"),
    (dict(alpha=-0.1), "alpha"),
    (dict(dtype="float16"), "dtype"),
    (dict(moving="yes"), "moving"),
    (dict(dx="0.04"), "dx"),
    (dict(snapshots=(0.3,)), "snapshots"),
    (dict(error_region=(5.0, 1.0)), "error_region"),
    (dict(error_region=(0.0, 200.0)), "error_region"),
]


@pytest.mark.parametrize("change,field", BAD)
def test_bad_scenes_raise_naming_the_field(change, field):
    with pytest.raises(ValueError) as e:
        js.propagation().replace(**change)
    assert str(e.value).startswith(field), str(e.value)


def test_bad_source_fields():
    with pytest.raises(ValueError, match="sources.direction"):
        js.Source(-10, 0, 50, 50, 0)
    with pytest.raises(ValueError, match="sources.omega"):
        js.Source(-10, 0, 50, -1, 1)


def test_toml_roundtrip_and_errors(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(
        'preset = "propagation"\nkernel = "quintic"\nalpha = 0.03\nbeta = 0.5\n'
    )
    sc = js.load_scene(f)
    assert sc.kernel == "quintic" and sc.viscosity == "monaghan" and sc.alpha == 0.03
    g = tmp_path / "custom.toml"
    g.write_text(
        'name = "mine"\ndomain = [-5.0, 40.0]\nend_time = 0.1\nerror_region = [0.0, 40.0]\nerror_P = 10.0\n'
        '[[sources]]\nlo = -5.0\nhi = 0.0\namplitude = 10.0\nomega = 80.0\ndirection = 1\n'
    )
    sc2 = js.load_scene(g)
    assert sc2.sources[0].omega == 80.0 and sc2.domain == ((-5.0, 40.0),)
    bad = tmp_path / "bad.toml"
    bad.write_text("kernel = \n")
    with pytest.raises(ValueError, match="malformed TOML"):
        js.load_scene(bad)
    unk = tmp_path / "unk.toml"
    unk.write_text('preset = "pulse"\nviscocity = "off"\n')
    with pytest.raises(ValueError, match="unknown key"):
        js.load_scene(unk)
    with pytest.raises(ValueError, match="scene file"):
        js.load_scene(tmp_path / "missing.toml")


@settings(max_examples=60, deadline=None)
@example(dx=1.45e-230, h=1.45e-230, courant=1.45e-230, end_time=0.25, kernel="cubic")  # C*h/c0 underflowed
@example(dx=0.1, h=0.13, courant=1e-300, end_time=0.25, kernel="cubic")
@given(
    dx=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(0.01, 0.2)),
    h=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(0.01, 0.3)),
    courant=st.floats(allow_nan=True, allow_infinity=True),
    end_time=st.floats(-1, 1),
    kernel=st.sampled_from(["cubic", "quintic", "gaussian", "spline", ""]),
)
def test_fuzzed_scenes_are_valid_or_raise_valueerror(dx, h, courant, end_time, kernel):
    try:
        sc = js.propagation(dx=dx, h=h, courant=courant, end_time=end_time, kernel=kernel)
    except ValueError as e:
        assert ":" in str(e)  # "field: got ...; what is valid"
        return
    assert 0 < sc.dx <= sc.h and sc.courant > 0 and math.isfinite(sc.end_time) and sc.n_steps >= 1


def test_sizes_beyond_any_machine_are_refused_with_the_field():
    with pytest.raises(ValueError, match=r"dx: .*particles; at most"):
        js.propagation(dx=1e-7, h=1.3e-7)
    with pytest.raises(ValueError, match=r"courant: .*steps to end_time"):
        js.propagation(courant=1e-12)


def test_a_preset_drops_its_own_snapshots_past_a_shorter_end_time():
    with pytest.warns(js.scene.PresetAdjusted, match="0.12, 0.15"):
        sc = js.interference(end_time=0.1)
    assert sc.snapshots == (0.0, 0.03, 0.06, 0.09)
    with pytest.raises(ValueError, match="snapshots"):  # what the user gives explicitly is still refused
        js.interference(end_time=0.1, snapshots=(0.0, 0.12))


def test_the_cli_adapts_the_preset_and_says_so(capsys):
    from jaxsph.cli import main

    assert main(["run", "interference", "--end-time", "0.004", "--quiet", "--json"]) == 0
    err = capsys.readouterr().err
    assert err.count("warning: snapshots") == 1 and "0.03" in err


def test_a_preset_clips_its_error_region_to_a_shorter_domain():
    with pytest.warns(js.scene.PresetAdjusted, match="error_region"):
        sc = js.propagation(domain=(-10.0, 50.0), end_time=0.1)
    assert sc.error_region == (0.0, 50.0)
    with pytest.raises(ValueError, match="error_region"):
        js.propagation(domain=(-10.0, 50.0), end_time=0.1, error_region=(0.0, 90.0))


def test_a_radial_preset_grows_its_box_to_hold_the_wave_at_a_larger_h():
    import warnings

    from jaxsph.scene import PresetAdjusted

    base = js.pulse3d()
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        sc = js.pulse3d(h=0.25)
    assert any(issubclass(x.category, PresetAdjusted) and "box grows" in str(x.message) for x in w)
    support = js.get_kernel("cubic").radius(0.25)
    reach = 340.0 * sc.end_time + 4 * 0.3 + 2 * support
    assert all(lo <= -reach and hi >= reach for lo, hi in sc.domain)
    assert sc.domain[0][1] > base.domain[0][1]
    assert js.pulse3d(h=0.15).domain == base.domain  # never shrinks, unchanged when it already holds the run


def test_a_users_own_domain_too_small_is_told_the_domain_that_holds_the_run():
    rp = js.RadialPulse((0.0, 0.0), 0.3, 50.0)
    with pytest.raises(ValueError) as e:
        js.Scene(domain=((-2.2, 2.2), (-2.2, 2.2)), dx=0.1, h=0.25, end_time=0.3 / 340, radial_pulses=(rp,))
    msg = str(e.value)
    assert "holds this run" in msg and "e-1" not in msg.split("holds")[0][-40:]
    lo, hi = (float(v) for v in msg.split("a domain[0] of (")[1].split(")")[0].split(","))
    assert lo <= -2.5 and hi >= 2.5  # c0 T + 4 sigma + two supports = 0.3 + 1.2 + 1.0 m
    js.Scene(domain=((lo, hi), (lo, hi)), dx=0.1, h=0.25, end_time=0.3 / 340, radial_pulses=(rp,))  # and it does
