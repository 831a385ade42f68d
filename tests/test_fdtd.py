"""The grid baseline (jaxsph/fdtd.py) against the theory: the staggered
leap-frog converges at second order in space and time, and its fourth-order
stencil at fourth order in space once the time step is small; the source
strips drive the same travelling wave as the SPH scenes'."""
import numpy as np
import pytest

import jaxsph as js
from jaxsph import fdtd, metrics
from jaxsph.scene import convergence_pulse


def _rms(sc, r):
    return float(metrics.errors(sc, r.p, r.x[:, None], r.t, metrics.scene_error_mask(sc))["rms"])


def test_second_order_converges_at_second_order():
    dxs = (0.2, 0.1, 0.05)
    err = [_rms(sc, fdtd.fdtd_run(sc, 2, 0.5)) for sc in (convergence_pulse(dx=d, h=max(0.13, 1.3 * d)) for d in dxs)]
    assert 1.9 < metrics.fitted_order(dxs, err) < 2.1, err


def test_fourth_order_stencil_converges_at_fourth_order_in_space():
    dxs = (0.4, 0.2, 0.1)
    err = [_rms(sc, fdtd.fdtd_run(sc, 4, 0.02)) for sc in (convergence_pulse(dx=d, h=max(0.13, 1.3 * d)) for d in dxs)]
    assert 3.7 < metrics.fitted_order(dxs, err) < 4.4, err
    # at C = 0.5 the leap-frog's time error takes over: second order again
    err2 = [_rms(sc, fdtd.fdtd_run(sc, 4, 0.5)) for sc in (convergence_pulse(dx=d, h=max(0.13, 1.3 * d)) for d in dxs)]
    assert metrics.fitted_order(dxs, err2) < 3.0


def test_sources_drive_the_travelling_wave():
    """The strip's wave against the plane wave's theory: first order overall
    (the theory's front is a kink, p = 0 ahead of s = c0 t) and better behind
    it (measured 1.5: the kink's short waves trail behind the front)."""
    from jaxsph.analytic import theory_pressure

    base = js.propagation(end_time=0.05, moving=False)
    whole, behind = [], []
    for d in (0.08, 0.04):
        sc = base.replace(dx=d, h=max(base.h, 1.3 * d))
        r = fdtd.fdtd_run(sc, 2, 0.9)
        p, th = np.asarray(r.p), np.asarray(theory_pressure(sc, r.x, r.t))
        field = (r.x >= 0.0) & (r.x <= 340.0 * r.t + 2.0)
        calm = (r.x >= 0.0) & (r.x <= 340.0 * r.t - 2.0)
        whole.append(np.sqrt(np.mean((p - th)[field] ** 2)))
        behind.append(np.sqrt(np.mean((p - th)[calm] ** 2)))
    assert whole[1] < 1e-3 * 50 and 1.6 < whole[0] / whole[1] < 2.6, whole
    assert behind[0] / behind[1] > 2.5 and behind[1] < whole[1], behind


def test_bad_settings_are_refused():
    sc = convergence_pulse()
    for kw, msg in ((dict(order=3), "fdtd order"), (dict(order=4, courant=0.9), "fdtd courant"),
                    (dict(courant=0.0), "fdtd courant")):
        with pytest.raises(ValueError, match=msg):
            fdtd.fdtd_run(sc, **kw)
    with pytest.raises(ValueError, match="1D"):
        fdtd.fdtd_run(js.pulse2d())
    assert fdtd.fdtd_stability_limit(4) == pytest.approx(6 / 7)
    assert np.isfinite(np.asarray(fdtd.fdtd_run(sc, 4, 6 / 7).p)).all()
