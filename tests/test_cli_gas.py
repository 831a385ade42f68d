"""The gas tubes on the command line: run and calibrate, their JSON, their exit codes."""
import json

import pytest

from jaxsph.cli import main


def _json(capsys, argv):
    rc = main(argv)
    out = capsys.readouterr().out
    assert rc == 0, out
    return json.loads(out)


def test_run_sod_reports_its_named_errors_and_writes_its_figure(tmp_path, capsys):
    png = tmp_path / "sod.png"
    r = _json(capsys, ["run", "sod", "--particles", "80", "--near", "4", "--json", "--plot", str(png)])
    assert r["n_particles"] == 90 and r["n_left"] == 80 and r["n_right"] == 10
    for k in ("l1_rho", "mean_rho", "l1_u", "l1_p", "tv_excess_u", "run_s", "compile_s", "signal_speed", "window"):
        assert k in r
    # the pair rate counts the pairs inside a support (2 a particle at h/dx 1.2: R eta = 2.4 spacings
    # a side), not the slots evaluated for them (each particle's 2 near offsets a side, and far rows)
    n_all = r["n_particles"] + 2 * (r["window"] + 1)  # the reservoirs' particles too
    assert 1.5 * n_all < r["pairs_per_step"] < 2.5 * n_all and r["pair_slots_per_step"] > 2 * r["pairs_per_step"]
    assert 0 < r["far_most"] <= r["far_capacity"] and r["near"] < r["window"]
    # Sod's L1(rho) at 90 particles: of order h at the shock and contact, ~3e-2 (1.2e-2 at 360)
    assert 1e-2 < r["l1_rho"] < 8e-2
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_run_whose_streams_cross_exits_3_naming_the_step(capsys):
    rc = main(["run", "noh", "--particles", "60", "--smoothing", "fixed", "--beta", "0", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 3 and "crossed" in err and "step" in err


def test_calibrate_sod_moves_alpha_and_beta_and_reports_their_sensitivity(capsys):
    r = _json(capsys, ["calibrate", "sod", "--particles", "40", "--density", "summation", "--free", "alpha,beta",
                       "--iterations", "3", "--json"])
    assert set(r["values"]) == {"alpha", "beta"} and set(r["sensitivity"]) == {"alpha", "beta"}
    assert r["objective"] <= r["objective_start"]
    assert r["iterations"] == 3 and isinstance(r["converged"], bool) and r["stop"]
    assert r["errors"]["l1_rho"] > 0 and r["weight"] == 0.02


def test_map_sod_calibrates_each_point(tmp_path, capsys):
    rows = _json(capsys, ["map", "sod", "--particles", "40", "--h-ratio", "1.0", "--iterations", "2", "--json",
                          "--out", str(tmp_path)])
    assert len(rows) == 1 and rows[0]["status"] == "ok" and rows[0]["n_left"] == 40 and rows[0]["eta"] == 1.0
    r = rows[0]
    assert r["objective"] <= r["objective_start"] and r["sensitivity_beta"] != 0.0
    assert (tmp_path / "map.csv").exists() and (tmp_path / "map.json").exists()


def test_run_steepening_reports_its_errors_against_fubini_and_draws_them(tmp_path, capsys):
    png = tmp_path / "wave.png"
    r = _json(capsys, ["run", "steepening", "--sigma", "0.5", "--particles", "200", "--json", "--plot", str(png)])
    assert r["scene"] == "steepening" and r["particles"] == 200 and r["eos"] == "isentropic"
    # 200 particles a wavelength at sigma 0.5: 3.1e-3 (docs/steepening.md's convergence table)
    assert 2e-3 < r["rms_u"] < 4.5e-3 and abs(r["harmonics"][1] / r["harmonics_exact"][1] - 1) < 0.02
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    lin = _json(capsys, ["run", "steepening", "--sigma", "0.1", "--particles", "100", "--eos", "linear",
                         "--form", "symmetric", "--json"])
    assert lin["eos"] == "linear" and lin["form"] == "symmetric" and lin["rms_u"] > 1e-2


def test_calibrate_steepening_moves_alpha_downhill(capsys):
    r = _json(capsys, ["calibrate", "steepening", "--sigma", "1.5", "--particles", "100", "--iterations", "3",
                       "--start", "0.1,0", "--json"])
    assert r["l1_u"] < r["l1_u_start"] and r["values"]["alpha"] > 0.1
    assert abs(r["sensitivity"]["beta"]) < 0.1 * abs(r["sensitivity"]["alpha"])


@pytest.mark.slow
def test_map_steepening_finds_beta_only_where_the_sound_is_loud(tmp_path, capsys):
    """Three wavelengths of travel, 100 particles a wavelength: at Mach 1e-4 (still linear,
    σ 2e-3) β_Π moves J by under 1e-3 of itself; at Mach 0.1 (σ 2.3, past the shock) by percent."""
    rows = _json(capsys, ["map", "steepening", "--amplitude", "0.0344,34.4", "--particles", "100",
                          "--iterations", "3", "--json", "--out", str(tmp_path / "m")])
    quiet, loud = rows
    assert quiet["status"] == loud["status"] == "ok" and quiet["sigma"] < 0.01 < 2 < loud["sigma"]
    assert abs(quiet["dj_beta"]) < 1e-3 < 1e-2 < abs(loud["dj_beta"])
    assert (tmp_path / "m" / "map.csv").read_text().startswith("amplitude,mach,particles")


def test_run_driven_reports_the_finite_amplitude_errors_and_the_study_s_drive_exits_3(tmp_path, capsys):
    png = tmp_path / "driven.png"
    r = _json(capsys, ["run", "driven", "--amplitude", "5000", "--dx", "0.1", "--json", "--plot", str(png)])
    assert r["scene"] == "driven" and r["source_drive"] == "riemann" and r["n_particles"] == 1001
    # at dx 0.1 (h = dx, Courant 0.1) 6.0e-3 (3.1e-4 behind the front), the linear wave 0.117 off
    assert r["rms_u"] < 8e-3 and r["rms_u_behind"] < 5e-4 and r["rms_linear"] > 0.1
    assert abs(r["u0"] - 5000 / 340.0) < 1e-12 and len(r["sensors"]) == 4
    assert png.stat().st_size > 10_000
    rc = main(["run", "driven", "--source-drive", "pu", "--dx", "0.1", "--end-time", "0.08"])
    err = capsys.readouterr().err
    assert rc == 3 and "particles crossed" in err and "step" in err
