"""The viscosity map: each point's α* is the minimum of ε_pre (against a brute
scan), its row's numbers are the runs' own, an interrupted map resumes losing
no finished point, the law recovers a known law and is the one the package
ships, and ``--alpha law`` uses it on every subcommand."""
import json
import math

import numpy as np
import pytest

import jaxsph as js
from jaxsph import viscosity_law as vl
from jaxsph import viscosity_map as vm
from jaxsph.cli import main
from jaxsph.gradients import loss_lanes, value_and_grad

#: a small driven point: 209 particles, 271 steps
BASE = ("propagation", {"end_time": 0.05, "domain": ((-10.0, 40.0),), "error_region": (0.0, 40.0)})
SETTING = dict(dx=0.24, h_ratio=3.25)


@pytest.fixture(scope="module")
def row():
    return vm.map_point(BASE, SETTING, beta=0.5)


def test_newton_finds_the_minimum_of_a_brute_scan(row):
    sc = vm.point_scene(BASE, SETTING, 0.5)
    a = row["alpha_star"]
    assert row["status"] == "ok" and 0.01 < a < 0.5, row
    assert row["converged"] is True and row["stop"].startswith("converged: the Newton step")
    # the exact gradient vanishes there (relative to its size at alpha = 0)
    _, g = value_and_grad(sc, a, 0.5, free=("alpha",))
    _, g0 = value_and_grad(sc, 0.0, 0.5, free=("alpha",))
    assert abs(float(g[0])) < 1e-3 * abs(float(g0[0]))
    # a scan around it: every neighbour is no lower, and a parabola through the scan has its vertex at a
    h = 0.02
    scan = np.array([a - 2 * h, a - h, a, a + h, a + 2 * h])
    e = np.array(loss_lanes(sc, [(x, 0.5) for x in scan], strategy="sequential"))
    assert e[2] <= e.min() * (1 + 1e-12)
    c2, c1, _ = np.polyfit(scan - a, e, 2)
    assert abs(-c1 / (2 * c2)) < 0.1 * row["alpha_uncertainty"] + 1e-4
    # the uncertainty is where eps rises by 0.1%: the parabola says the same within 10%
    assert row["alpha_uncertainty"] == pytest.approx(math.sqrt(1e-3 * e[2] / c2), rel=0.1)


def test_the_row_is_the_runs_own_numbers(row):
    sc = vm.point_scene(BASE, SETTING, 0.5)
    e0, es = loss_lanes(sc, [(0.0, 0.5), (row["alpha_star"], 0.5)], strategy="sequential")
    assert row["eps_zero"] == pytest.approx(e0, rel=1e-10)
    assert row["eps_star"] == pytest.approx(es, rel=1e-10)
    assert row["gain"] == pytest.approx(1 - es / e0, rel=1e-9) and row["gain"] > 0.01
    assert row["ppw"] == pytest.approx(2 * math.pi * 340.0 / 50.0 / 0.24)
    assert row["n_steps"] == sc.n_steps and row["kind"] == "driven"
    # beta's sensitivity is the relative change of eps over beta's range 0-10 (two of the same runs)
    eb = loss_lanes(sc, [(0.0, 0.0), (0.0, 10.0)], strategy="sequential")
    assert row["beta_sensitivity"] == pytest.approx((max(eb + [e0]) - min(eb + [e0])) / e0, rel=1e-8)


def test_a_smooth_pulse_resolved_finely_gains_nothing():
    # beta free where identifiable: not here (its whole range moves eps by < 0.1%), so it is held
    r = vm.map_point(("pulse", {"end_time": 0.01}), dict(dx=0.08, h_ratio=3.25), beta=0.5, free_beta=True)
    assert r["kind"] == "smooth" and r["status"] == "ok"
    assert r["alpha_star"] == 0.0 and r["gain"] == 0.0  # dε/dα > 0 at 0: the optimum is the bound
    assert not r["beta_identifiable"] and not r["beta_free"] and r["beta"] == 0.5


def test_beta_identifiable_is_calibrated_with_alpha_at_the_joint_minimum(capsys):
    # the CLI's --free-beta on the propagation preset at the row's spacing (beta's range moves eps by 0.1%)
    assert main(["map", "propagation", "--end-time", "0.05", "--dx", "0.24", "--free-beta", "--json", "--quiet"]) == 0
    (r,) = json.loads(capsys.readouterr().out)["rows"]
    assert r["beta_identifiable"] and r["beta_free"] and r["status"] == "ok"
    a, b = r["alpha_star"], r["beta"]
    sc = vm.point_scene(("propagation", {"end_time": 0.05}), dict(dx=0.24), 0.5)
    (e, g), (_, g0) = (value_and_grad(sc, x, y) for x, y in ((a, b), (0.0, 0.5)))
    assert float(e) == pytest.approx(r["eps_star"], rel=1e-10)
    # first-order conditions of the box-constrained minimum: d eps/d alpha = 0 inside,
    # d eps/d beta = 0 inside or pointing out of the box on a bound
    assert abs(float(g[0])) < 1e-3 * abs(float(g0[0]))
    if b >= vm.BETA_MAX:
        assert float(g[1]) < 0
    else:
        assert abs(float(g[1])) < 1e-3 * abs(float(g0[1]))
    # no neighbour in the box is lower, and freeing beta is never worse than holding it
    nb = [(a - 0.01, b), (a + 0.01, b), (a, b - 1.0), (a, min(b + 1.0, vm.BETA_MAX))]
    assert min(loss_lanes(sc, nb, strategy="sequential")) >= r["eps_star"] * (1 - 1e-12)
    held = vm.map_point(("propagation", {"end_time": 0.05}), dict(dx=0.24), beta=0.5)
    assert not held["beta_free"] and held["beta"] == 0.5
    assert r["eps_star"] <= held["eps_star"] * (1 + 1e-12)
    assert r["beta_uncertainty"] > 0 and r["eps_zero"] == pytest.approx(held["eps_zero"], rel=1e-10)


def test_an_interrupted_map_resumes_and_loses_no_finished_point(tmp_path, monkeypatch):
    grid = vm.MapGrid.of(dx=(0.24, 0.32), h_ratio=(3.25,))
    journal = tmp_path / "points.jsonl"
    calls = []
    real = vm.map_point

    def counting(base, setting, beta, strategy="auto", free_beta=False):
        calls.append(setting["dx"])
        if len(calls) == 2:
            raise KeyboardInterrupt  # the map is stopped during its second point
        return real(base, setting, beta, strategy, free_beta)

    monkeypatch.setattr(vm, "map_point", counting)
    with pytest.raises(KeyboardInterrupt):
        vm.viscosity_map(BASE, grid, journal=journal)
    with open(journal, "a") as f:
        f.write('{"key": "torn')  # and its last line was torn
    _, done = vm.read_journal(journal)
    assert [r["row"]["dx"] for r in done] == [0.24]
    calls.clear()
    monkeypatch.setattr(vm, "map_point", real)
    resumed = vm.viscosity_map(BASE, grid, journal=journal, resume=True,
                               progress=lambda d, n: calls.append((d, n)))
    assert calls[0] == (1, 2) and calls[-1] == (2, 2)  # only the second point ran
    fresh = vm.viscosity_map(BASE, grid)
    assert [r["alpha_star"] for r in resumed] == pytest.approx([r["alpha_star"] for r in fresh], rel=1e-12)
    with pytest.raises(ValueError, match="different map"):
        vm.viscosity_map(BASE, vm.MapGrid.of(dx=(0.24,)), journal=journal, resume=True)


def test_bad_grids_are_refused_before_anything_runs():
    with pytest.raises(ValueError, match="unknown axis"):
        vm.MapGrid.of(spacing=(0.1,))
    with pytest.raises(ValueError, match="h_ratio"):
        vm.MapGrid.of(h_ratio=(0.0,))
    with pytest.raises(ValueError, match="no sources"):
        vm.viscosity_map("pulse", vm.MapGrid.of(omega=(50.0,)))


def _rows(law_fn, kind="driven"):
    out = []
    for ppw in (50.0, 100.0, 200.0, 400.0):
        for hr in (2.5, 3.0, 3.5):
            for k in ("cubic", "quintic"):
                a, g = law_fn(ppw, hr, k)
                out.append(dict(kind=kind, ppw=ppw, h_ratio=hr, courant=0.04, kernel=k, integrator="liu",
                                moving=True, dim=1, beta=0.5, alpha_star=a, gain=g, status="ok"))
    return out


def test_the_fit_recovers_a_known_law_and_says_where_it_extrapolates():
    true = lambda p, hr, k: (0.2 - 0.05 * math.log10(p) + 0.01 * hr + (0.02 if k == "quintic" else 0.0),  # noqa: E731
                             0.01 * hr)
    rows = _rows(true) + _rows(lambda p, hr, k: (0.0, 0.0), kind="smooth")
    law = vl.fit_law(rows)
    f = law.fits["driven"]
    assert f["spec"]["numeric"] == ["ppw", "h_ratio"] and list(f["spec"]["categorical"]) == ["kernel"]
    assert f["alpha_coef"] == pytest.approx([0.2, -0.05, 0.01, 0.02], abs=1e-12)
    assert f["alpha_rms"] < 1e-12
    q = dict(kind="driven", ppw=150.0, h_ratio=2.8, courant=0.04, kernel="quintic", integrator="liu", moving=True,
             dim=1)
    assert law.predict(q)[0] == pytest.approx(true(150.0, 2.8, "quintic")[0], abs=1e-12)
    assert law.extrapolation(q) == []
    far = dict(q, ppw=1000.0, integrator="symplectic", kernel="gaussian")
    notes = " ".join(law.extrapolation(far))
    assert "ppw" in notes and "integrator" in notes and "kernel" in notes
    assert law.predict(dict(q, kind="smooth")) == (0.0, 0.0)  # every smooth alpha* was 0
    # fitted in 1D, the law's alpha in 2D/3D delivers the same damping: scaled by the ratio of the
    # viscous damping rates of the two lattices at the row's k dx (1.32 / 1.65 here)
    from jaxsph.analysis import viscous_damping_rate

    for d, lo, hi in ((2, 1.25, 1.45), (3, 1.55, 1.8)):
        rates = [viscous_damping_rate("quintic", 2.8, 2 * math.pi / 150.0, alpha=1.0, c0=340.0, h=0.3, dim=n)[0]
                 for n in (1, d)]
        assert lo < rates[0] / rates[1] < hi
        assert law.predict(dict(q, dim=d))[0] == pytest.approx(law.predict(q)[0] * rates[0] / rates[1], rel=1e-12)
        assert law.predict(dict(q, dim=d))[1] == law.predict(q)[1]
        assert "damping ratio" in " ".join(law.extrapolation(dict(q, dim=d)))
    assert vl.Law.from_dict(json.loads(json.dumps(law.to_dict()))).predict(q) == law.predict(q)


def test_the_fit_recovers_a_law_that_reaches_zero_where_a_line_cannot():
    # alpha* = max(0, 1.7 - 0.8 log10 ppw + 0.05 h/dx): 0 at the finest points (the optimum on the
    # bound), as the smooth pulse's map; the clipped form fitted recovers the law, the line through
    # the zeros does not (its residual here 0.052)
    true = lambda p, hr, k: (max(0.0, 1.7 - 0.8 * math.log10(p) + 0.05 * hr), 0.0)  # noqa: E731
    rows = [r for r in _rows(true, kind="smooth") if r["kernel"] == "cubic"]
    assert sum(r["alpha_star"] == 0 for r in rows) == 4
    f = vl.fit_law(rows).fits["smooth"]
    assert f["alpha_coef"] == pytest.approx([1.7, -0.8, 0.05], abs=1e-8) and f["alpha_rms"] < 1e-9
    X = np.array([[1.0, math.log10(r["ppw"]), r["h_ratio"]] for r in rows])
    y = np.array([r["alpha_star"] for r in rows])
    line = np.linalg.lstsq(X, y, rcond=None)[0]
    assert np.sqrt(np.mean((np.maximum(0.0, X @ line) - y) ** 2)) > 0.01


def test_the_shipped_law_is_the_fit_of_the_shipped_map_and_a_rerun_agrees():
    from importlib import resources

    shipped = json.loads(resources.files("jaxsph").joinpath("data/viscosity_map.json").read_text())
    law = vl.shipped_law()
    refit = vl.fit_law(shipped["rows"])
    eps = np.finfo(float).eps
    for kind, f in law.fits.items():
        g = refit.fits[kind]
        if f["alpha_coef"] is None:
            assert g["alpha_coef"] is None
            continue
        # the clipped fit is an exact least squares on its active rows (viscosity_law._clipped_fit), so a refit
        # on another machine agrees to round-off: cond(X_A) eps, times a margin of 100 for the SVD's own steps
        cond = vl.clipped_fit_condition(shipped["rows"], law, kind)
        rows = [dict(r) for r in shipped["rows"] + shipped["held_out"] if r["status"] == "ok" and r["kind"] == kind]
        pred = np.array([law.predict(r)[0] for r in rows])
        again = np.array([refit.predict(r)[0] for r in rows])
        assert cond < 1e4
        tol = 100 * cond * eps
        if vl.identified(shipped["rows"], law, kind):  # else a setting constant on the active rows leaves one free
            assert np.max(np.abs(np.subtract(g["alpha_coef"], f["alpha_coef"]))) <= tol * np.max(np.abs(f["alpha_coef"]))
        assert again == pytest.approx(pred, rel=tol, abs=tol * np.max(pred))
    # the cheapest shipped point, rerun here, gives its row
    ok = [r for r in shipped["rows"] if r["status"] == "ok"]
    r0 = min(ok, key=lambda r: r["n_particles"] * r["n_steps"])
    setting = {k: r0[k] for k in vm.AXES if r0.get(k) is not None}
    again = vm.map_point(r0["scene"], setting, beta=r0["beta"])
    assert again["alpha_star"] == pytest.approx(r0["alpha_star"], rel=1e-6, abs=1e-9)
    assert again["eps_star"] == pytest.approx(r0["eps_star"], rel=1e-9)
    # and the held-out points meet the law's promise: its alpha is never worse than none, and eps at it lies
    # within 1% of eps at alpha* but where the step is near the symplectic limit (C 1.91 of 1.93: the map's
    # alpha* there is 0.017-0.025 within +- 0.0012, and the law misses it; docs/calibration.md says so)
    held = [h for h in shipped["held_out"] if h["status"] == "ok"]
    assert len(held) >= 10 and all(h["eps_law"] <= h["eps_zero"] for h in held)
    assert all(h["excess"] < 0.01 for h in held if vl.nearness(h) < 0.8**4)
    # the README's example, the propagation preset as shipped (1,068 particles per wavelength), is inside the fit
    preset = next(h for h in held if h["scene"] == "propagation" and h["dx"] == 0.04 and h["h_ratio"] == 3.25)
    assert preset["excess"] < 0.005 and preset["eps_law"] < preset["eps_zero"]
    assert vl.shipped_law().extrapolation(dict(vl.settings_row(js.propagation()))) == []


def test_alpha_law_on_run_calibrate_and_sweep(tmp_path, capsys):
    argv = ["propagation", "--end-time", "0.05", "--dx", "0.16", "--h", "0.52"]
    sc = js.propagation(alpha=0.0, beta=0.5, end_time=0.05, dx=0.16, h=0.52)
    a_law, gain, _ = vl.law_alpha(sc)
    assert a_law > 0
    assert main(["run", *argv, "--alpha", "law", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["alpha"] == pytest.approx(a_law, rel=1e-12) and out["law"]["expected_gain"] == pytest.approx(gain)
    assert main(["run", *argv, "--alpha", "law"]) == 0
    err = capsys.readouterr().err
    assert f"alpha_Pi = {a_law:.4g} from the viscosity law" in err
    assert main(["calibrate", *argv, "--alpha", "law", "--free", "alpha", "--iterations", "1", "--json"]) == 0
    cal = json.loads(capsys.readouterr().out)
    assert cal["history"][0]["alpha"] == pytest.approx(a_law, rel=1e-12)  # the law's alpha is the start
    assert main(["sweep", "propagation", "--end-time", "0.05", "--dx", "0.16,0.24", "--h", "0.52",
                 "--alpha", "0,law", "--beta", "0.5", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    for dx in (0.16, 0.24):
        want = vl.law_alpha(js.propagation(alpha=0.0, beta=0.5, end_time=0.05, dx=dx, h=0.52))[0]
        assert sorted(r["alpha"] for r in rows if r["dx"] == dx) == pytest.approx(sorted([0.0, want]), abs=1e-15)


def test_the_map_command_writes_its_files(tmp_path, capsys):
    out = tmp_path / "m"
    assert main(["map", "pulse", "--end-time", "0.01", "--dx", "0.08,0.16", "--out", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    # two points cannot test a law of two coefficients (an intercept and log ppw): none is fitted, and it says so
    assert "no law: " in text and "smooth: 2 points for 2 coefficients" in text and "2 of 2 points converged" in text
    # S_beta in per cent, as calibrate prints a sensitivity, the columns named on the table's head
    rows_txt = [ln for ln in text.splitlines() if ln.strip().startswith("cubic")]
    assert len(rows_txt) == 2 and all(ln.rstrip().endswith("%") for ln in rows_txt)
    assert "ppw: particles per wavelength" in text and "S_beta" in text
    for f in ("map.csv", "map.png", "points.jsonl"):
        assert (out / f).stat().st_size > 0
    assert not (out / "law.json").exists()
    # resumed with nothing left to do: the same rows, no point rerun
    assert main(["map", "pulse", "--end-time", "0.01", "--dx", "0.08,0.16", "--out", str(out), "--resume",
                 "--json"]) == 0
    again = json.loads(capsys.readouterr().out)["rows"]
    import csv

    with open(out / "map.csv") as f:
        first = list(csv.DictReader(f))
    assert [float(r["alpha_star"]) for r in first] == pytest.approx([r["alpha_star"] for r in again], rel=1e-12)


def _band():
    import dataclasses

    sc = vm.point_scene(BASE, SETTING, 0.5)
    return [sc.replace(sources=tuple(dataclasses.replace(s, omega=w) for s in sc.sources)) for w in (40.0, 70.0)]


def test_a_band_of_frequencies_is_the_lanes_of_one_program():
    """Item 3: the scenes of a band differ only in their sources' frequency,
    which is traced (Params.omega_scale): one compiled program gives each
    scene's own ε_pre and gradient, whichever way its lanes run."""
    import dataclasses

    from jaxsph.calibration import calibrate_robust, frequency_bands
    from jaxsph.gradients import _vg, _vg_key, value_and_grad_lanes

    band = _band()
    other = band[0].replace(sources=tuple(dataclasses.replace(s, omega=55.0) for s in band[0].sources), dx=0.2)
    groups = frequency_bands([band[0], other, band[1]])
    assert [[i for i, _ in m] for _, m in groups] == [[0, 2], [1]]  # another spacing: another program
    facs = [f for _, f in groups[0][1]]
    assert facs == pytest.approx([1.0, 70 / 40], rel=1e-14)
    alone = [value_and_grad(sc, 0.05, 0.5, free=("alpha",)) for sc in band]
    assert abs(float(alone[0][0]) / float(alone[1][0]) - 1) > 0.1  # the frequencies give different errors
    ref = groups[0][0]
    program = _vg(*_vg_key(ref, ("alpha",), "forward", None, None, True))
    before = program._cache_size()  # the reference's own run, its frequency tabulated
    for strategy in ("sequential", "vmap"):
        lanes, used = value_and_grad_lanes(ref, [(0.05, 0.5)] * 2, free=("alpha",), omegas=facs, strategy=strategy)
        assert used == strategy
        for (v, g), (v1, g1) in zip(lanes, alone):
            assert float(v) == pytest.approx(float(v1), rel=1e-12)
            assert float(g[0]) == pytest.approx(float(g1[0]), rel=1e-11)
    assert program._cache_size() == before + 1  # the band's frequencies: one more program
    # the robust calibration evaluates the band so: its first iteration is each scene's own run
    rob = calibrate_robust(band, free=("alpha",), start=(0.05, 0.5), iterations=1, strategy="vmap")
    assert rob.history[0]["eps_pre_scenes"] == pytest.approx([float(v) for v, _ in alone], rel=1e-12)
    with pytest.raises(ValueError, match="omegas: got"):
        value_and_grad_lanes(ref, [(0.05, 0.5)], omegas=[0.0])


@pytest.mark.slow
def test_a_robust_alpha_minimises_the_mean_and_the_worst_of_a_band():
    from jaxsph.calibration import calibrate_robust

    band = _band()
    singles = [vm.calibrate_alpha(sc)["alpha"] for sc in band]
    assert abs(singles[0] - singles[1]) > 0.005  # the band's members want different alphas
    mean = calibrate_robust(band, objective="mean", free=("alpha",), start=(0.0, 0.5), iterations=30)
    lo, hi = sorted(singles)
    assert lo < mean.alpha < hi
    gs = [float(value_and_grad(sc, mean.alpha, 0.5, free=("alpha",))[1][0]) for sc in band]
    g0 = [float(value_and_grad(sc, 0.0, 0.5, free=("alpha",))[1][0]) for sc in band]
    assert abs(np.mean(gs)) < 0.02 * abs(np.mean(g0))  # the mean's gradient vanishes there
    # each scene's eps at the robust alpha is that scene's own run
    per = [loss_lanes(sc, [(mean.alpha, 0.5)], strategy="sequential")[0] for sc in band]
    assert list(mean.eps_pre) == pytest.approx(per, rel=1e-10)
    assert mean.value == pytest.approx(np.mean(per), rel=1e-10) and mean.value < mean.value_start
    worst = calibrate_robust(band, objective="worst", free=("alpha",), start=(0.0, 0.5), iterations=30)
    # no alpha on a fine scan has a lower worst eps (to the scan's resolution)
    scan = np.linspace(0.0, 0.2, 21)
    e = np.array([loss_lanes(sc, [(a, 0.5) for a in scan], strategy="sequential") for sc in band])
    assert worst.value <= e.max(axis=0).min() * (1 + 1e-4)
    assert worst.value == pytest.approx(max(worst.eps_pre), rel=1e-12)


def test_robust_calibration_from_the_command_line(capsys):
    assert main(["calibrate", "propagation", "--end-time", "0.05", "--dx", "0.24", "--h", "0.78", "--beta", "0.5",
                 "--free", "alpha", "--omegas", "40,70", "--robust", "worst", "--iterations", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["objective"] == "worst" and len(out["scenes"]) == 2 and out["iterations"] == 3
    assert out["value"] == pytest.approx(max(s["eps_pre"] for s in out["scenes"]), rel=1e-12)


@pytest.mark.parametrize("m, alpha", [(2, 0.5), (4, 0.5), (20, 0.02)])
def test_the_linear_damping_rate_of_alpha_matches_a_decaying_mode(m, alpha):
    """docs/calibration.md's account of where viscosity pays rests on this rate."""
    from jaxsph.analysis import viscous_damping_rate
    from jaxsph.metrics import acoustic_energy

    L, dx, h = 10.0, 0.1, 0.3
    k = 2 * math.pi * m / L
    T = 4 * 2 * math.pi / (340.0 * k)
    sc = js.Scene(name="mode", domain=((0.0, L),), periodic=True, dx=dx, h=h, kernel="cubic", end_time=T,
                  courant=0.05, mode=js.StandingMode((m,), 1.0), error_P=1.0, moving=False, viscosity="monaghan",
                  alpha=alpha, beta=0.0, snapshots=(0.0, T))
    r = js.simulate(sc)
    E0, E1 = (float(acoustic_energy(r.snapshots.p[i], r.snapshots.u[i], sc)) for i in (0, 1))
    measured = -math.log(E1 / E0) / (2 * T)
    predicted = float(viscous_damping_rate("cubic", h / dx, k * dx, alpha=alpha, c0=340.0, h=h)[0])
    assert measured == pytest.approx(predicted, rel=0.05)
    # and without the viscosity the mode keeps its energy
    r0 = js.simulate(sc.replace(alpha=0.0))
    E_off = float(acoustic_energy(r0.snapshots.p[1], r0.snapshots.u[1], sc))
    assert abs(E_off / E0 - 1) < 0.05 * abs(E1 / E0 - 1)  # the loss is the viscosity's


@pytest.mark.parametrize("d", [2, pytest.param(3, marks=pytest.mark.slow)])
def test_on_a_d_dimensional_lattice_the_same_alpha_damps_a_plane_wave_less(d):
    """The mode above in a periodic strip (jaxsph.scene.extrude): its damping is the d-dimensional
    rate, 1.33 (2D, h = 2.5 dx) and 1.65 (3D, h = 2 dx: 9 sites across, not 11) times below the 1D
    one at the same alpha (a pair's share falls as the square of its direction's cosine to the
    wave): why the map's alpha* is larger in 2D."""
    from jaxsph.analysis import viscous_damping_rate
    from jaxsph.metrics import acoustic_energy
    from jaxsph.scene import extrude

    L, dx, h, m, alpha = 5.0, 0.2, 0.5 if d == 2 else 0.4, 2, 0.5
    k = 2 * math.pi * m / L
    T = 4 * 2 * math.pi / (340.0 * k)
    sc = extrude(js.Scene(name="mode", domain=((0.0, L),), periodic=True, dx=dx, h=h, kernel="cubic", end_time=T,
                          courant=0.05, mode=js.StandingMode((m,), 1.0), error_P=1.0, moving=False,
                          viscosity="monaghan", alpha=alpha, beta=0.0, snapshots=(0.0, T)), d)
    r = js.simulate(sc)
    E0, E1 = (float(acoustic_energy(r.snapshots.p[i], r.snapshots.u[i], sc)) for i in (0, 1))
    measured = -math.log(E1 / E0) / (2 * T)
    rate = {n: float(viscous_damping_rate("cubic", h / dx, k * dx, alpha=alpha, c0=340.0, h=h, dim=n)[0])
            for n in (1, d)}
    assert measured == pytest.approx(rate[d], rel=0.05)
    assert rate[1] / rate[d] > 1.25


def test_advise_reports_what_the_laws_alpha_buys_at_its_winner():
    import argparse
    import types

    from jaxsph.advise.search import Candidate
    from jaxsph.cli.advise import _law_at_winner
    from jaxsph.metrics import evaluate

    base = js.propagation(end_time=0.05)
    cand = Candidate(dx=0.24, ratio=3.25, kernel="cubic", integrator="liu", courant=0.04, moving=True,
                     dtype="float64")
    adv = types.SimpleNamespace(scene=base, metric="rms")
    got = _law_at_winner(adv, types.SimpleNamespace(candidate=cand), argparse.Namespace(quiet=True, json=True))
    sc = cand.scene(base)
    a, _, _ = vl.law_alpha(sc.replace(viscosity="monaghan"))
    assert got["alpha"] == pytest.approx(a, rel=1e-12) and a > 0
    want = evaluate(sc.replace(viscosity="monaghan", alpha=a, beta=got["beta"]),
                    js.simulate(sc.replace(viscosity="monaghan", alpha=a, beta=got["beta"])))["rms"]
    off = evaluate(sc, js.simulate(sc))["rms"]
    assert got["rms"] == pytest.approx(want, rel=1e-12) and got["rms_without"] == pytest.approx(off, rel=1e-12)
    assert got["buys"] == pytest.approx(1 - want / off, rel=1e-9)


def test_points_that_differ_in_courant_number_share_a_program_and_give_their_own_rows():
    grid = vm.MapGrid.of(dx=(0.24,), h_ratio=(3.25,), courant=(0.04, 0.08))
    shared = vm.map_points(BASE, grid.points(), beta=0.5)
    for setting, r in zip(grid.points(), shared):
        alone = vm.map_point(BASE, setting, beta=0.5)
        assert r["courant"] == setting["courant"] and r["n_steps"] == alone["n_steps"]
        for k in ("eps_zero", "eps_star", "beta_sensitivity"):
            assert r[k] == pytest.approx(alone[k], rel=1e-9), k
        assert r["alpha_star"] == pytest.approx(alone["alpha_star"], rel=1e-7, abs=1e-9)
    assert shared[0]["n_steps"] != shared[1]["n_steps"]
    with pytest.raises(ValueError, match="more than the Courant number or the source frequency"):
        vm.map_points(BASE, [dict(dx=0.24), dict(dx=0.32)], beta=0.5)


def test_points_that_differ_in_source_frequency_share_a_program_and_give_their_own_rows():
    # the frequency traced (Params.omega_scale): the two points' runs are lanes of one program
    grid = vm.MapGrid.of(dx=(0.24,), h_ratio=(3.25,), omega=(40.0, 70.0))
    assert len(vm._shared_programs(grid.points())) == 1
    shared = vm.map_points(BASE, grid.points(), beta=0.5)
    for setting, r in zip(grid.points(), shared):
        alone = vm.map_point(BASE, setting, beta=0.5)
        assert r["omega"] == setting["omega"] and r["ppw"] == pytest.approx(alone["ppw"], rel=1e-14)
        for k in ("eps_zero", "eps_star", "beta_sensitivity"):
            assert r[k] == pytest.approx(alone[k], rel=1e-9), k
        assert r["alpha_star"] == pytest.approx(alone["alpha_star"], rel=1e-7, abs=1e-9)
    assert abs(shared[0]["alpha_star"] - shared[1]["alpha_star"]) > 0.005  # the band's points want different alphas


@pytest.mark.slow
def test_a_free_beta_in_courant_lanes_gives_each_points_own_joint_minimum():
    grid = vm.MapGrid.of(dx=(0.24,), h_ratio=(3.25,), courant=(0.04, 0.08))
    shared = vm.map_points(BASE, grid.points(), beta=0.5, free_beta=True)
    for setting, r in zip(grid.points(), shared):
        alone = vm.map_point(BASE, setting, beta=0.5, free_beta=True)
        assert r["beta_free"] and alone["beta_free"]
        for k in ("alpha_star", "beta", "eps_star"):
            assert r[k] == pytest.approx(alone[k], rel=1e-7, abs=1e-9), k


@pytest.mark.slow
def test_a_map_over_dimension_calibrates_the_plane_wave_in_a_periodic_strip():
    # the same driven point in 1D and 2D (fixed particles): the 2D point is the scene extruded into
    # the narrowest periodic strip (13 sites at h = 2.5 dx), its row its own runs' numbers, and its
    # alpha* the 2D run's minimum (the exact gradient vanishes there)
    base = ("propagation", {"end_time": 0.03, "domain": ((-10.0, 20.0),), "error_region": (0.0, 20.0)})
    grid = vm.MapGrid.of(dx=(0.32,), h_ratio=(2.5,), moving=(False,), dim=(1, 2))
    rows = vm.viscosity_map(base, grid)
    assert [r["dim"] for r in rows] == [1, 2] and all(r["status"] == "ok" for r in rows)
    assert rows[1]["n_particles"] == 13 * rows[0]["n_particles"]
    sc = vm.point_scene(base, dict(dx=0.32, h_ratio=2.5, moving=False, dim=2), 0.5)
    assert sc.dim == 2 and sc.domain[1] == (0.0, pytest.approx(13 * 0.32))
    a = rows[1]["alpha_star"]
    es, g = value_and_grad(sc, a, 0.5, free=("alpha",))
    e0, g0 = value_and_grad(sc, 0.0, 0.5, free=("alpha",))
    assert rows[1]["eps_zero"] == pytest.approx(float(e0), rel=1e-10)
    assert rows[1]["eps_star"] == pytest.approx(float(es), rel=1e-10)
    assert 0 < a and abs(float(g[0])) < 1e-3 * abs(float(g0[0]))
    with pytest.raises(ValueError, match="dim"):
        vm.MapGrid.of(dim=(4,))
    with pytest.raises(ValueError, match="only a 1D scene"):
        vm.viscosity_map("pulse2d", vm.MapGrid.of(dim=(3,)))


def test_the_map_script_refuses_to_ship_a_quick_law(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    law = (root / "jaxsph" / "data" / "law.json").read_bytes()
    r = subprocess.run([sys.executable, str(root / "scripts" / "viscosity_map.py"), "--quick", "--ship", "--quiet",
                        "--out", str(tmp_path / "m")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "--ship" in r.stderr and "--quick" in r.stderr
    assert (root / "jaxsph" / "data" / "law.json").read_bytes() == law and not (tmp_path / "m").exists()


def test_a_point_whose_newton_is_cut_short_says_it_did_not_converge():
    cal = vm.calibrate_alpha(vm.point_scene(BASE, SETTING, 0.5), max_iter=1)
    assert cal["converged"] is False and cal["stop"].startswith("not converged: 1 iterations")


def test_outside_its_fit_the_law_reads_the_nearest_fitted_setting_or_refuses(capsys):
    law = vl.shipped_law()
    fine = js.propagation(dx=0.02, h=0.065, alpha=0.0)  # 2,136 particles per wavelength: past the fit's 1,124
    a, gain, notes = vl.law_alpha(fine, law)
    row = vl.settings_row(fine)
    hi = law.fits["driven"]["spec"]["ranges"]["ppw"][1]
    assert row["ppw"] > hi and any("ppw" in n and "read at" in n for n in notes)
    assert a == pytest.approx(law.predict(dict(row, ppw=hi))[0], rel=1e-12)
    a_x, _, notes_x = vl.law_alpha(fine, law, extrapolate=True)
    assert a_x != a and any("outside the fitted" in n for n in notes_x)
    # a setting the map never ran (the smooth scenes were mapped with liu only): refused, exit 2, before any run
    with pytest.raises(ValueError, match="integrator = symplectic"):
        vl.law_alpha(js.pulse(integrator="symplectic", courant=0.5, alpha=0.0), law)
    argv = ["run", "pulse", "--integrator", "symplectic", "--courant", "0.5", "--end-time", "0.002", "--alpha", "law"]
    assert main(argv + ["--json"]) == 2
    err = capsys.readouterr().err
    assert "--alpha law" in err and "--extrapolate" in err
    assert main(argv + ["--extrapolate", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["law"]["extrapolated"] is True and out["law"]["extrapolation"]
    assert main(["run", "propagation", "--dx", "0.02", "--end-time", "0.002", "--alpha", "law", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["law"]["clipped"] is True and out["alpha"] == pytest.approx(a, rel=1e-12)
