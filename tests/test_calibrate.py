"""Calibration: gradients against central finite differences (float64), forward
= reverse, history and exact resume, projection, and the calibrated alpha_Pi
against a brute-force scan (shortened scenes)."""
import json

import jax
import numpy as np
import pytest

import jaxsph as js
from jaxsph.calibration import calibrate, landscape, load_target, make_loss, value_and_grad


def short(name, **kw):
    base = dict(moving=False, alpha=0.03, beta=0.5)
    if name == "propagation":
        base.update(end_time=0.05)
    else:
        base.update(end_time=0.06, snapshots=())
    base.update(kw)
    return js.PRESETS[name](**base)


@pytest.mark.parametrize("moving, name", [(False, "propagation"), (False, "interference"),
                                          pytest.param(True, "propagation", marks=pytest.mark.slow),
                                          pytest.param(True, "interference", marks=pytest.mark.slow)])
def test_gradients_match_central_differences(name, moving):
    sc = short(name, moving=moving, end_time=0.02)
    loss = jax.jit(make_loss(sc))
    th = np.array([0.03, 0.5])
    vf, gf = value_and_grad(sc, *th, mode="forward")
    vr, gr = value_and_grad(sc, *th, mode="reverse")
    assert float(vf) == pytest.approx(float(loss(*th)), rel=1e-13)
    # a step per parameter: d eps/d beta is ~4 orders smaller than d eps/d alpha, and
    # eps is smooth in beta on a much longer scale, so beta gets a 100x larger step
    for i, h in ((0, 1e-4), (1, 1e-2)):
        tp, tm = th.copy(), th.copy()
        tp[i] += h
        tm[i] -= h
        fd = (float(loss(*tp)) - float(loss(*tm))) / (2 * h)
        # relative 1e-6 for both; measured agreement is 1e-7 (alpha) and 1e-8 (beta)
        assert float(gf[i]) == pytest.approx(fd, rel=1e-6), (i, float(gf[i]), fd)
    np.testing.assert_allclose(np.asarray(gr), np.asarray(gf), rtol=1e-9)
    assert abs(float(gf[1])) < 1e-2 * abs(float(gf[0]))


@pytest.mark.parametrize("moving", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_forward_mode_tuning_gives_the_plain_programs_gradient(moving):
    """calibrate's forward-mode gradient runs with tangents inside the storing
    conditionals (gradient_tuning): the same gradient, to 1e-11, as jacfwd of
    the loss built with no performance device at all (Tuning.plain())."""
    sc = short("propagation", moving=moving, end_time=0.02)
    loss = make_loss(sc, tuning=js.Tuning.plain())
    th = jax.numpy.asarray([0.03, 0.5])
    plain = jax.jit(jax.jacfwd(lambda t: loss(t[0], t[1])))(th)
    v, tuned = value_and_grad(sc, 0.03, 0.5, mode="forward")
    np.testing.assert_allclose(np.asarray(tuned), np.asarray(plain), rtol=1e-11)
    assert float(v) == pytest.approx(float(loss(0.03, 0.5)), rel=1e-12)


def test_one_free_parameter_gives_its_partial():
    sc = short("propagation", end_time=0.02)
    _, g2 = value_and_grad(sc, 0.03, 0.5)
    _, g1 = value_and_grad(sc, 0.03, 0.5, free=("beta",))
    assert g1.shape == (1,) and float(g1[0]) == pytest.approx(float(g2[1]), rel=1e-10)


def test_projection_keeps_parameters_nonnegative():
    # on the pulse scene viscosity only hurts: the optimum is the bound alpha = 0
    sc = js.pulse(moving=False, end_time=0.01, alpha=0.02, beta=0.5)
    c = calibrate(sc, free=("alpha",), iterations=8)
    assert all(r["alpha"] >= 0 for r in c.history)
    assert c.history[-1]["next"]["alpha"] == 0.0 and c.eps_pre <= c.eps_pre_start


def test_history_is_synced_and_resume_is_exact(tmp_path):
    sc = js.pulse(moving=False, end_time=0.006, alpha=0.05, beta=0.5)
    kw = dict(iterations=6, learning_rate=0.3)
    full = calibrate(sc, history=tmp_path / "full.jsonl", **kw)
    lines = (tmp_path / "full.jsonl").read_text().splitlines()
    assert "header" in json.loads(lines[0]) and len(lines) == 7
    # interrupt after 3 iterations, with a torn 4th line
    part = tmp_path / "part.jsonl"
    part.write_text("\n".join(lines[:4]) + "\n" + lines[4][: len(lines[4]) // 2])
    res = calibrate(sc, history=part, resume=True, **kw)
    assert res.resumed_from == 3
    a = [(r["alpha"], r["beta"], r["eps_pre"]) for r in full.history]
    b = [(r["alpha"], r["beta"], r["eps_pre"]) for r in res.history]
    assert a == b  # bit for bit: the optimiser state came back exactly
    again = [json.loads(x) for x in part.read_text().splitlines()]
    assert [r["iteration"] for r in again[1:]] == list(range(6))


def test_resume_refuses_another_calibration(tmp_path):
    sc = js.pulse(moving=False, end_time=0.004, alpha=0.05)
    calibrate(sc, history=tmp_path / "h.jsonl", iterations=2)
    with pytest.raises(ValueError, match="different calibration"):
        calibrate(sc, history=tmp_path / "h.jsonl", iterations=2, learning_rate=0.1, resume=True)


def test_an_existing_history_is_never_replaced_unasked(tmp_path, capsys):
    from jaxsph.cli import main

    sc = js.pulse(moving=False, end_time=0.004, alpha=0.05)
    h = tmp_path / "h.jsonl"
    h.write_text("what the user wrote\n")
    with pytest.raises(ValueError, match="exists; resume to continue it, or overwrite"):
        calibrate(sc, history=h, iterations=1)
    assert h.read_text() == "what the user wrote\n"
    argv = ["calibrate", "pulse", "--fixed", "--end-time", "0.004", "--alpha", "0.05", "--iterations", "1",
            "--free", "alpha", "--history", str(h), "--quiet"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--history" in err and "--resume" in err and "--overwrite" in err
    assert h.read_text() == "what the user wrote\n"
    assert main(argv + ["--resume", "--overwrite"]) == 2
    assert main(argv + ["--overwrite"]) == 0
    assert "header" in json.loads(h.read_text().splitlines()[0])


def test_bad_calibration_input():
    sc = js.pulse(end_time=0.004)
    for kw, field in ((dict(free=("gamma",)), "free"), (dict(iterations=0), "iterations"),
                      (dict(learning_rate=-1.0), "learning_rate"), (dict(optimizer="newton"), "optimizer"),
                      (dict(start=(-0.1, 0.5)), "start"), (dict(mode="sideways"), "mode")):
        with pytest.raises(ValueError, match=field):
            calibrate(sc, iterations=kw.pop("iterations", 1), **kw)


@pytest.mark.parametrize("name", ["propagation", pytest.param("interference", marks=pytest.mark.slow)])
def test_calibrated_alpha_matches_brute_force(name):
    sc = short(name)
    alphas = np.arange(0.0, 0.1001, 0.0025)
    E = landscape(sc, alphas, [0.5])[:, 0]
    a_brute = alphas[int(np.argmin(E))]
    assert 0.0 < a_brute < 0.1  # an interior minimum on these shortened scenes
    cal = calibrate(sc.replace(alpha=0.0), free=("alpha",), iterations=30)
    assert abs(cal.alpha - a_brute) <= 0.0025, (cal.alpha, a_brute)
    assert cal.eps_pre <= E.min() * (1 + 1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["propagation", "interference"])
def test_both_free_no_worse_than_2d_brute_force(name):
    sc = short(name, end_time=0.03)
    alphas, betas = np.arange(0.0, 0.1001, 0.0025), np.arange(0.0, 2.0001, 0.25)
    E = landscape(sc, alphas, betas)
    cal = calibrate(sc.replace(alpha=0.0, beta=0.5), iterations=30)
    flat = (E.max(axis=1) - E.min(axis=1)) / E.min(axis=1)  # relative spread along beta per alpha
    assert np.median(flat) < 1e-3  # the landscape is nearly flat along beta
    # so beta is not identifiable: held at its start, alpha calibrated along beta = 0.5, and the
    # 2D minimum lies less than the identifiability threshold below it
    assert cal.beta == 0.5 and next(i for i in cal.identifiability if i.name == "beta").held
    k = int(np.argmin(np.abs(betas - 0.5)))
    assert cal.eps_pre <= E[:, k].min() * (1 + 1e-6)
    assert cal.eps_pre <= E.min() * (1 + 1e-3)


def test_reference_target_from_a_finer_run(tmp_path):
    # a run's own saved field as the target: its loss is 0 at its own alpha, and the gradient pulls back there
    from jaxsph.cli import main

    f = tmp_path / "ref.npz"
    assert main(["run", "pulse", "--end-time", "0.006", "--fixed", "--alpha", "0.05", "--beta", "0", "--quiet",
                 "--save", str(f)]) == 0
    tgt = load_target(f)
    sc = js.pulse(end_time=0.006, moving=False, alpha=0.05)
    v, g = value_and_grad(sc, 0.05, 0.0, target=tgt)
    assert float(v) < 1e-12
    v2, g2 = value_and_grad(sc, 0.08, 0.0, target=tgt)
    assert float(v2) > 1e-8 and float(g2[0]) > 0


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["propagation", "interference"])
@pytest.mark.parametrize("moving", [False, True])
def test_forward_and_reverse_mode_agree_on_the_full_presets(preset, moving):
    """Both modes on the presets as users run them (reverse with checkpointing
    every sqrt(n) steps), to 1e-8 relative."""
    sc = js.PRESETS[preset](moving=moving, snapshots=())
    vf, gf = value_and_grad(sc, 0.03, 0.5, mode="forward")
    vr, gr = value_and_grad(sc, 0.03, 0.5, mode="reverse")
    assert float(vr) == pytest.approx(float(vf), rel=1e-12)
    np.testing.assert_allclose(np.asarray(gr), np.asarray(gf), rtol=1e-8)
    assert abs(float(gf[0])) > 1e-8  # a real gradient, not a vanishing one


def test_a_calibration_says_whether_it_converged_and_stops_when_it_has(capsys):
    """The stopping rule (calibration.convergence): the secant's distance to the minimum under 1e-4 in
    alpha. Met: it stops before its iterations are spent, and eps_pre 2e-4 either side is no lower;
    cut short: it says so, in the result, the JSON and the text."""
    from jaxsph.calibration import CONVERGE_XTOL, DEFAULT_SCALE
    from jaxsph.cli import main

    sc = js.propagation(end_time=0.02, moving=False, alpha=0.0, beta=0.5)
    cal = calibrate(sc, free=("alpha",), iterations=40)
    assert cal.converged and cal.iterations < 40 and cal.stop.startswith("converged after")
    tol = CONVERGE_XTOL * DEFAULT_SCALE["alpha"]
    e = landscape(sc, [cal.alpha - 2 * tol, cal.alpha, cal.alpha + 2 * tol], [0.5])[:, 0]
    assert e[1] <= min(e[0], e[2])
    short = calibrate(sc, free=("alpha",), iterations=3)
    assert not short.converged and short.iterations == 3 and short.stop.startswith("not converged after 3")
    argv = ["calibrate", "propagation", "--end-time", "0.02", "--fixed", "--free", "alpha", "--alpha", "0",
            "--beta", "0.5", "--iterations", "3", "--quiet"]
    assert main(argv + ["--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["converged"] is False and out["stop"] == short.stop
    assert main(argv) == 0
    assert "not converged after 3 iterations" in capsys.readouterr().out
