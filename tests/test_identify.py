"""What a calibration can identify: sensitivities against runs over each
parameter's range, a flat parameter held (or, forced free, kept from
drifting), and the uncertainty from the curvature against the loss itself."""
import json

import jax
import numpy as np
import pytest

import jaxsph as js
from jaxsph import identify
from jaxsph.calibration import calibrate, make_loss
from jaxsph.cli import main
from jaxsph.scene import Source


def _propagation(amplitude):
    return js.propagation(moving=False, end_time=0.1, alpha=0.0, beta=0.0,
                          sources=(Source(-10.0, 0.0, amplitude, 50.0, 1),))


def test_beta_sensitivity_grows_with_the_amplitude_across_the_threshold():
    # beta mu^2 is quadratic in the velocity: at 50 Pa the whole range 0..10 moves eps_pre by
    # ~0.05%, at 5 kPa by ~2.2% (measured), either side of the 0.1% threshold
    s50 = identify.sensitivities(_propagation(50.0), [(0.0, 0.0)], ("alpha", "beta"))[0]
    s5k = identify.sensitivities(_propagation(5000.0), [(0.0, 0.0)], ("beta",))[0]
    assert 3e-4 < s50["beta"] < 8e-4, s50
    assert 1.5e-2 < s5k["beta"] < 3e-2, s5k
    assert s50["alpha"] > 0.1  # alpha 0..0.5 changes eps_pre by more than 10%
    # the definition: the spread of eps_pre over {start, range ends} relative to the start
    sc = _propagation(50.0)
    loss = jax.jit(make_loss(sc, tuning=js.default_tuning(sc)))
    e = [float(loss(0.0, b)) for b in (0.0, 10.0)]
    assert s50["beta"] == pytest.approx(abs(e[1] - e[0]) / e[0], rel=1e-9)


def _interference():
    return js.interference(moving=False, end_time=0.06, snapshots=(), alpha=0.0, beta=0.5)


def test_a_flat_parameter_is_held_and_the_other_calibrated():
    sc = _interference()
    cal = calibrate(sc, start=(0.0, 0.5), iterations=20)
    ida = {i.name: i for i in cal.identifiability}
    assert ida["alpha"].identifiable and not ida["alpha"].held
    assert not ida["beta"].identifiable and ida["beta"].held and ida["beta"].sensitivity < identify.THRESHOLD
    assert cal.beta == 0.5 and all(r["beta"] == 0.5 for r in cal.history)
    assert cal.calibrated == ("alpha",) and set(cal.history[0]["grad"]) == {"alpha"}
    # alpha lands on the brute-force minimum along alpha (beta at its start)
    alphas = np.arange(0.0, 0.0601, 0.0025)
    E = js.landscape(sc, alphas, [0.5])[:, 0]
    assert 0 < alphas[int(np.argmin(E))] < 0.06  # an interior minimum
    assert abs(cal.alpha - alphas[int(np.argmin(E))]) <= 0.0025
    # the uncertainty: eps_pre rises by TOLERANCE of its minimum that far from alpha*
    d = ida["alpha"].uncertainty
    assert d is not None and 0 < d < 0.05
    loss = jax.jit(make_loss(sc, tuning=js.default_tuning(sc)))
    rise = [(float(loss(cal.alpha + s * d, 0.5)) - cal.eps_pre) / cal.eps_pre for s in (-1, 1)]
    assert all(0.5 * identify.TOLERANCE < r < 1.5 * identify.TOLERANCE for r in rise), rise


def test_forced_free_a_flat_parameter_cannot_drift():
    sc = _interference()
    cal = calibrate(sc, start=(0.0, 0.5), iterations=6, force_free=True)
    ib = next(i for i in cal.identifiability if i.name == "beta")
    assert not ib.held and not ib.identifiable
    # Adam's unweighted step moves beta by about lr * scale = 1 per iteration, whatever its
    # gradient; weighted by S/FULL_STEP (< 0.1) it moves by less than a tenth of that
    w = identify.step_weights({"beta": ib.sensitivity}, ("beta",))[0]
    assert w < 0.1
    drift = abs(cal.history[-1]["next"]["beta"] - 0.5)
    assert drift < 6 * 2.0 * 0.5 * w + 1e-12, (drift, w)
    assert drift > 0  # it is free: it moved


def test_nothing_identifiable_returns_the_start():
    sc = _interference()
    cal = calibrate(sc, start=(0.02, 0.5), free=("beta",), iterations=5)
    assert cal.iterations == 0 and (cal.alpha, cal.beta) == (0.02, 0.5) and cal.identifiability[0].held
    assert cal.eps_pre == pytest.approx(float(js.evaluate(sc.replace(alpha=0.02), js.simulate(
        sc.replace(alpha=0.02)))["eps_pre"]), rel=1e-9)


def test_the_cli_reports_each_parameter(capsys, tmp_path):
    argv = ["calibrate", "interference", "--fixed", "--end-time", "0.06", "--snapshots", "0.06", "--start", "0,0.5",
            "--iterations", "3", "--quiet"]
    assert main(argv + ["--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    idf = out["identifiability"]
    assert idf["beta"]["identifiable"] is False and idf["beta"]["held"] is True and out["beta"] == 0.5
    assert idf["alpha"]["identifiable"] is True and idf["alpha"]["uncertainty"] > 0
    assert 0 < idf["beta"]["sensitivity"] < identify.THRESHOLD and out["calibrated"] == ["alpha"]
    assert main(argv + ["--plot", str(tmp_path / "c.png"), "--landscape-grid", "3x2"]) == 0
    text = capsys.readouterr().out
    assert "beta_Pi   not identifiable on this scene" in text and "held at 0.5" in text
    assert "alpha_Pi  identifiable" in text and (tmp_path / "c.png").stat().st_size > 10_000


@pytest.mark.slow
def test_interference_preset_alpha_identifiable_beta_held():
    # the full preset (moving particles) from (0, 0.5): alpha lands where the brute-force scan of
    # the moving preset puts its minimum (0.0376), beta comes back as its start
    cal = calibrate(js.interference(), start=(0.0, 0.5))
    ida = {i.name: i for i in cal.identifiability}
    assert cal.alpha == pytest.approx(0.0376, abs=5e-4) and cal.beta == 0.5
    assert ida["beta"].held and ida["beta"].sensitivity < identify.THRESHOLD and ida["alpha"].identifiable
    # docs/calibration.md's row, each number as printed there: S 172% and 0.056%, alpha 0.03763 +- 0.0051
    # (the sensitivities are runs at the start, deterministic; alpha to the stopping rule's 1e-4)
    assert ida["alpha"].sensitivity == pytest.approx(1.72, abs=0.005)
    assert ida["beta"].sensitivity == pytest.approx(5.6e-4, abs=0.05e-4)
    assert cal.converged and cal.alpha == pytest.approx(0.03763, abs=1e-4)
    assert ida["alpha"].uncertainty == pytest.approx(0.0051, abs=0.00005)
