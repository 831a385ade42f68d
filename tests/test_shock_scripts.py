"""The shock scripts run and write the tables docs/shocks.md shows (shortened; slow)."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPTS = Path(__file__).parent.parent / "scripts"


def _run(args, tmp_path):
    r = subprocess.run([sys.executable, *args, "--out", str(tmp_path), "--quiet"], cwd=SCRIPTS,
                       capture_output=True, text=True, timeout=1200)
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout


@pytest.mark.slow
def test_shock_table_quick(tmp_path):
    _run(["shock_table.py", "--quick", "--iterations", "2"], tmp_path)
    rows = json.loads((tmp_path / "shock_table.json").read_text())["rows"]
    assert any(r["row"].startswith("PySPH mpm") for r in rows)
    cal = [r for r in rows if "sensitivity_beta" in r]
    assert len(cal) == 2 and all(r["l1_rho"] > 0 for r in cal)


@pytest.mark.slow
def test_shock_stability_quick(tmp_path):
    _run(["shock_stability.py", "--quick"], tmp_path)
    rows = json.loads((tmp_path / "shock_stability.json").read_text())
    assert rows[0]["scene"] == "sod" and 0.3 < rows[0]["c_max"] < 2.0


@pytest.mark.slow
def test_shock_speed(tmp_path):
    _run(["shock_speed.py", "--repeats", "1"], tmp_path)
    res = json.loads((tmp_path / "shock_speed.json").read_text())
    assert set(res["grad_vs_forward"]) == {"grad_forward", "grad_reverse"} and res["pairs_per_s"]["linear"] > 0


@pytest.mark.slow
def test_steepening_forms_quick(tmp_path):
    _run(["steepening_forms.py", "--quick"], tmp_path)
    rows = json.loads((tmp_path / "steepening_forms.json").read_text())["forms"]
    assert rows[0]["form"] == "consistent" and rows[0]["errors"][1]["rms_u"] < 2e-3


@pytest.mark.slow
def test_cost_steepening_quick(tmp_path, capsys):
    from jaxsph.cli import main

    assert main(["cost", "steepening", "--quick", "--repeats", "1", "--out", str(tmp_path), "--quiet"]) == 0
    data = json.loads((tmp_path / "steepening_cost.json").read_text())
    assert len(data["rows"]) == 16 and (tmp_path / "steepening_cost.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_steepening_stability_quick(tmp_path):
    """At 100 particles a wavelength the sine keeps its accuracy to about C 0.54 and goes bad
    (particles cross) at C 2."""
    _run(["steepening_stability.py", "--quick"], tmp_path)
    rows = json.loads((tmp_path / "steepening_stability.json").read_text())
    assert 0.3 < rows[0]["c_max"] < 1.0 and rows[0]["bad_at"] == 2.0 and "crossed" in rows[0]["bad_why"]


@pytest.mark.slow
def test_driven_wave_quick(tmp_path):
    _run(["driven_wave.py", "--quick"], tmp_path)
    rows = json.loads((tmp_path / "driven_wave.json").read_text())["drive"]
    assert rows[0]["rms_u"] < 1e-2 and rows[0]["rms_linear"] > 0.1

