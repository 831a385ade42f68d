"""Bad input: every CLI command and option, TOML files with wrong types, NaN,
inf, unknown keys or broken syntax, give a message and exit code 2, no traceback."""
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxsph.cli import main

BAD_ARGV = [
    ["run", "propagation", "--alpha", "nan"],
    ["run", "propagation", "--beta", "-1"],
    ["run", "propagation", "--h", "inf"],
    ["run", "propagation", "--dx", "0"],
    ["run", "propagation", "--integrator", "euler"],
    ["run", "propagation", "--source-drive", "x"],
    ["run", "propagation", "--dt-scale", "c"],
    ["run", "propagation", "--viscosity", "strong"],
    ["run", "propagation", "--sensors", "1,a"],
    ["run", "propagation", "--sensors", "500"],
    ["run", "propagation", "--sensor-stride", "0"],
    ["run", "propagation", "--snapshots", "0.5"],
    ["run", "propagation", "--fixed", "--moving"],
    ["run"],
    ["fly", "propagation"],
    ["calibrate", "pulse", "--free", "gamma"],
    ["calibrate", "pulse", "--iterations", "0"],
    ["calibrate", "pulse", "--lr", "-1"],
    ["calibrate", "pulse", "--start", "0.1"],
    ["calibrate", "pulse", "--optimizer", "newton"],
    ["calibrate", "pulse", "--mode", "sideways"],
    ["calibrate", "pulse", "--resume"],
    ["calibrate", "pulse", "--target", "/nonexistent.npz"],
    ["sweep", "pulse", "--courant", "0.02,-0.04"],
    ["sweep", "pulse", "--kernel", "box"],
    ["sweep", "pulse", "--strategy", "threads"],
]


@pytest.mark.parametrize("argv", BAD_ARGV, ids=[" ".join(a) for a in BAD_ARGV])
def test_bad_cli_input_exits_2(argv, capsys):
    try:
        rc = main(argv)
    except SystemExit as e:
        rc = e.code
    assert rc == 2
    err = capsys.readouterr().err
    assert "error" in err and "Traceback" not in err


TOMLS = {
    "syntax": "kernel = \n",
    "unknown key": 'preset = "pulse"\nviscocity = "off"\n',
    "wrong type": 'preset = "pulse"\ndx = "0.04"\n',
    "nan": 'preset = "pulse"\nh = nan\n',
    "inf": 'preset = "pulse"\ncourant = inf\n',
    "bool as number": 'preset = "pulse"\nend_time = true\n',
    "bad source": 'preset = "propagation"\n[[sources]]\nlo = -10.0\nhi = 0.0\namplitude = 50.0\nomega = -5.0\n',
    "source key": 'preset = "propagation"\n[[sources]]\nlo = -10.0\nhi = 0.0\nampl = 50.0\nomega = 5.0\n',
    "bad preset": 'preset = "tsunami"\n',
    "sources not a list": 'preset = "propagation"\nsources = 3\n',
    "pulse not periodic": 'preset = "propagation"\n[pulse]\ncenter = 10.0\nhalf_width = 2.0\namplitude = 1.0\n',
}


@pytest.mark.parametrize("name", sorted(TOMLS))
def test_bad_toml_exits_2(name, tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(TOMLS[name])
    assert main(["run", str(f), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("jaxsph: error:") and "Traceback" not in err


@settings(max_examples=40, deadline=None)
@given(key=st.sampled_from(["dx", "h", "courant", "end_time", "c0", "rho0", "alpha", "beta", "error_P"]),
       value=st.one_of(st.floats(max_value=-1e-300, allow_nan=False), st.sampled_from([float("nan"), float("inf")]),
                       st.text(max_size=3), st.booleans(), st.just([1.0])))
def test_fuzzed_bad_scalar_fields_fail_cleanly(key, value):
    import jaxsph as js

    with pytest.raises(ValueError) as e:
        js.pulse(**{key: value})
    assert str(e.value).startswith(key)


@pytest.mark.parametrize("dx,what", [("0.00001", "GiB"), ("0.001", "lattice sites within")])
def test_a_scene_too_big_for_this_machine_is_refused_up_front(dx, what, capsys):
    """h/dx = 13,000 (pairs beyond memory) and h/dx = 130 (offsets beyond what
    compiles in reasonable time) are refused with the estimate and what would
    be valid, before anything is built."""
    rc = main(["run", "propagation", "--dx", dx, "--h", "0.13", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and what in err and "use" in err
