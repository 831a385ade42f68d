"""`jaxsph cost --quick`: outputs produced and consistent with physics (never a wall-clock bound)."""
import csv

import pytest

import jaxsph as js
from jaxsph.cli import main
from jaxsph.cost import headline, halving_cost, pareto
from jaxsph.metrics import evaluate


def _quick_cost_run(out):
    assert main(["cost", "propagation", "--quick", "--repeats", "1", "--quiet", "--out", str(out)]) == 0
    rows = list(csv.DictReader(open(out / "cost.csv")))
    for r in rows:
        for k in ("rms", "eps_pre", "run_s", "dx", "h", "courant"):
            r[k] = float(r[k])
        r["stable"] = r["stable"] == "True"
    return rows


def _outputs_exist(out, rows):
    assert (out / "cost_propagation.png").read_bytes()[:4] == b"\x89PNG"
    assert (out / "dispersion.png").read_bytes()[:4] == b"\x89PNG"
    md = (out / "cost.md").read_text()
    assert "Least time to that accuracy" in md
    assert "Advised (`jaxsph advise propagation --rms" in md  # the plot's star, every factor at once
    grid = list(csv.DictReader(open(out / "grid.csv")))  # the FDTD front beside SPH's
    assert {int(r["order"]) for r in grid} == {2, 4} and "grid baseline" in md
    rms = [float(r["rms"]) for r in grid if r["order"] == "2"]
    assert rms == sorted(rms, reverse=True)  # finer grids are more accurate
    assert {r["factor"] for r in rows} >= {"study settings", "dx at h/dx=3", "dx at h=0.13", "h/dx at dx=0.04",
                                          "courant, liu", "courant, symplectic", "kernel", "particles", "precision",
                                          "viscosity"}


def _rms_falls_with_dx_at_integer_ratio(rows):
    s = sorted((r for r in rows if r["factor"] == "dx at h/dx=3"), key=lambda r: -r["dx"])
    assert len(s) >= 3 and all(a["rms"] > b["rms"] for a, b in zip(s, s[1:]))


def _pareto_front_is_not_dominated(rows):
    rows = pareto(rows)
    front = [r for r in rows if r["pareto"]]
    assert front
    for r in front:
        assert not any(o["run_s"] < r["run_s"] and o["rms"] < r["rms"] for o in rows if o["stable"])
    assert halving_cost(rows) is None or halving_cost(rows) > 0


def _the_cheaper_setting_really_is_as_accurate(rows):
    ref, best = headline(rows)
    assert best["rms"] <= ref["rms"]
    # rerun the winner from its settings: its RMS error is no worse than the study settings'
    sc = js.propagation(snapshots=(), end_time=0.025, kernel=best["kernel"], dx=best["dx"], h=best["h"],
                        integrator=best["integrator"], courant=best["courant"],
                        moving=best["moving"] == "True", dtype=best["dtype"])
    if best["viscosity"] == "monaghan":
        sc = sc.replace(viscosity="monaghan", alpha=float(best["alpha"]), beta=0.5)
    again = evaluate(sc, js.simulate(sc))
    study = evaluate(js.propagation(snapshots=(), end_time=0.025), js.simulate(js.propagation(end_time=0.025)))
    assert again["rms"] <= study["rms"]


# the quick cost run takes minutes: one slow test runs it once and checks it four ways
# (a module fixture would run it once per xdist worker that draws one of four tests)
@pytest.mark.slow
def test_the_quick_cost_run(tmp_path):
    rows = _quick_cost_run(tmp_path)
    _outputs_exist(tmp_path, rows)
    _rms_falls_with_dx_at_integer_ratio(rows)
    _pareto_front_is_not_dominated(rows)
    _the_cheaper_setting_really_is_as_accurate(rows)


def test_bisection_finds_the_symplectic_limit():
    from jaxsph.analysis import stability_limit
    from jaxsph.cost import measured_stability_limit

    lim = stability_limit("cubic", 3.25, "symplectic")["courant"]
    m = measured_stability_limit("cubic", "symplectic", False, run_length=0.5, iterations=6)
    assert 0.9 * lim < m <= lim * 1.02  # measured 1.89 against the analysed 1.925 over 2.5 s




@pytest.mark.slow
def test_cost_on_a_2d_preset(tmp_path):
    # `jaxsph cost pulse2d --quick`: variants relative to the 2D preset; the winner, rerun, is as accurate
    from jaxsph.cli import main

    assert main(["cost", "pulse2d", "--quick", "--repeats", "1", "--quiet", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "cost_pulse2d.png").read_bytes()[:4] == b"\x89PNG"
    rows = list(csv.DictReader(open(tmp_path / "cost.csv")))
    assert {r["factor"] for r in rows} >= {"study settings", "dx at h/dx=2", "dx at h=0.2", "h/dx at dx=0.1",
                                          "courant, symplectic", "particles"}
    assert any(r["factor"] == "particles" and r["label"] == "moving" for r in rows)
    ref = next(r for r in rows if r["factor"] == "study settings")
    base = js.pulse2d()
    sc = base.replace(end_time=base.end_time / 10)
    assert float(ref["rms"]) == pytest.approx(evaluate(sc, js.simulate(sc))["rms"], rel=1e-9)
