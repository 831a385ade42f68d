"""The CLI: JSON output equals the API's numbers, outputs are written, bad input exits 2."""
import json

import numpy as np
import pytest

import jaxsph as js
from jaxsph.cli import main
from jaxsph.metrics import evaluate

KEYS = {"eps_pre", "rms", "l2_rel", "linf", "n_particles", "n_steps", "dt", "compile_s", "run_s", "alpha", "beta",
        "courant", "kernel", "integrator", "dx", "h", "moving", "provenance"}


def test_run_json_matches_api(capsys, tmp_path):
    png, npz = tmp_path / "f.png", tmp_path / "f.npz"
    rc = main(["run", "pulse", "--end-time", "0.01", "--alpha", "0.1", "--fixed", "--json", "--plot", str(png),
               "--save", str(npz)])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)  # one JSON object, nothing else
    assert KEYS <= set(out)
    assert out["alpha"] == 0.1 and out["beta"] == 0.5 and out["moving"] is False  # the one default beta_Pi
    assert out["provenance"]["dtype"] == "float64"
    sc = js.pulse(end_time=0.01, alpha=0.1, moving=False)
    assert out["eps_pre"] == pytest.approx(evaluate(sc, js.simulate(sc))["eps_pre"], rel=1e-12)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    d = np.load(npz)
    assert d["p"].shape == (500,) and d["x"].shape == (500, 1)
    assert np.sqrt(np.mean((d["p"] - d["p_theory"]) ** 2)) == pytest.approx(out["rms"], rel=1e-9)


def test_run_plain_output(capsys):
    assert main(["run", "pulse", "--end-time", "0.005", "--float32", "--quiet"]) == 0
    text = capsys.readouterr().out
    for word in ("eps_pre", "particles", "steps", "compile", "run", "particle-steps/s", "float32"):
        assert word in text


def test_viscosity_off_forces_standard_sph(capsys):
    main(["run", "pulse", "--end-time", "0.005", "--alpha", "1.0", "--viscosity", "off", "--json"])
    a = json.loads(capsys.readouterr().out)
    main(["run", "pulse", "--end-time", "0.005", "--json"])
    b = json.loads(capsys.readouterr().out)
    assert a["viscosity"] == "off" and a["eps_pre"] == b["eps_pre"]


def test_snapshots_saved(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text('preset = "interference"\nend_time = 0.03\nsnapshots = [0.0, 0.015, 0.03]\n')
    npz = tmp_path / "i.npz"
    assert main(["run", str(f), "--save", str(npz), "--quiet"]) == 0
    d = np.load(npz)
    assert d["snapshot_p"].shape[0] == 3
    np.testing.assert_array_equal(d["snapshot_p"][-1], d["p"])


@pytest.mark.parametrize("argv,needle", [
    (["run", "nosuch"], "scene"),
    (["run", "pulse", "--dx", "-1"], "dx"),
    (["run", "pulse", "--kernel", "box"], "kernel"),
    (["run", "pulse", "--courant", "abc"], "--courant"),
    (["run", "propagation", "--end-time", "1"], "end_time"),
])
def test_bad_input_exits_2_with_a_message(argv, needle, capsys):
    with pytest.raises(SystemExit) as e:
        raise SystemExit(main(argv))
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_unstable_run_exits_3(capsys):
    assert main(["run", "pulse", "--courant", "3", "--fixed", "--quiet"]) == 3
    err = capsys.readouterr().err
    assert "unstable at step" in err and " nan" not in err.lower()


def test_sensors_and_snapshots_from_the_cli(tmp_path, capsys):
    npz = tmp_path / "s.npz"
    rc = main(["run", "pulse", "--end-time", "0.004", "--sensors", "5,10", "--sensor-stride", "7",
               "--snapshots", "0,0.002", "--viscosity", "monaghan", "--save", str(npz), "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["effects"]) == {"viscosity", "sensors", "motion", "snapshots"}
    d = np.load(npz)
    assert d["sensor_p"].shape == (len(d["sensor_t"]), 2) and d["snapshot_p"].shape[0] == 2
    np.testing.assert_allclose(np.diff(d["sensor_t"]), 7 * out["dt"])


@pytest.mark.parametrize("preset", ["mode2d", pytest.param("pulse3d", marks=pytest.mark.slow)])
def test_2d_and_3d_presets_run_from_the_cli_with_plot_and_paraview_file(preset, capsys, tmp_path):
    import meshio

    png, vtu = tmp_path / "f.png", tmp_path / "f.vtu"
    args = ["run", preset, "--json", "--plot", str(png), "--save", str(vtu)]
    if preset == "pulse3d":
        args += ["--end-time", str(0.1 / 340)]
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    mesh = meshio.read(vtu)  # the file ParaView opens, read back
    p, pth, err = (mesh.point_data[k] for k in ("p", "p_theory", "error"))
    assert mesh.points.shape == (out["n_particles"], 3) and mesh.point_data["u"].shape == (out["n_particles"], 3)
    np.testing.assert_allclose(err, p - pth, atol=1e-12)
    sel = mesh.point_data["error_region"] > 0
    assert np.sqrt(np.mean(err[sel] ** 2)) == pytest.approx(out["rms"], rel=1e-9)
    if preset == "mode2d":
        assert np.all(mesh.points[:, 2] == 0.0)


def test_paraview_output_without_meshio_is_refused_before_running(tmp_path, monkeypatch, capsys):
    import jaxsph.io

    monkeypatch.setattr(jaxsph.io, "have_meshio", lambda: False)
    assert main(["run", "mode2d", "--save", str(tmp_path / "f.vtu")]) == 2
    assert "pip install 'jaxsph[paraview]'" in capsys.readouterr().err
    assert not (tmp_path / "f.vtu").exists()
