"""`jaxsph study --quick` reruns docs/physics.md §7 end to end at a reduced size."""
import csv

import pytest

from jaxsph.cli import main


@pytest.mark.slow
def test_quick_study(tmp_path, capsys):
    assert main(["study", "--quick", "--quiet", "--out", str(tmp_path)]) == 0
    for f in ("table2.csv", "table2.md", "report.md", "fig_propagation.png", "fig_interference_snapshots.png",
              "fig_interference.png", "fig_eps_kernel.png", "fig_eps_dx.png", "fig_eps_courant.png"):
        assert (tmp_path / f).stat().st_size > 0, f
    rows = list(csv.DictReader(open(tmp_path / "table2.csv")))
    for scene in ("propagation", "interference"):
        r = [x for x in rows if x["scene"] == scene]
        off = next(x for x in r if x["viscosity"] == "off")
        zero = next(x for x in r if x["viscosity"] == "monaghan" and float(x["alpha"]) == 0 and float(x["beta"]) == 0)
        # alpha = beta = 0 with Monaghan on is another program with the same numbers (to round-off:
        # the two programs fuse differently, measured 1e-15 relative)
        assert abs(float(zero["eps_pre"]) / float(off["eps_pre"]) - 1) < 1e-12
        assert len([x for x in r if float(x["beta"]) == 0.5]) == 5
        # viscosity lowers eps_pre on these scenes: the best of the alpha grid beats standard SPH
        assert min(float(x["eps_pre"]) for x in r if float(x["beta"]) == 0.5) < float(off["eps_pre"])
    report = (tmp_path / "report.md").read_text()
    assert "the same" in report and "DIFFERENT" not in report and "calibration finds" in report
    assert (tmp_path / "fig_propagation.png").read_bytes()[:4] == b"\x89PNG"
