"""Progress is compiled only when asked for, and reports by time: a quiet run's
program has no host callback; a run with progress calls the host about once
per REPORT_INTERVAL_S, starting its clock when the run (not the compile) starts."""
import io
import json

import jax
import numpy as np
import pytest

import jaxsph as js
from jaxsph.cli import Progress, main
from jaxsph.solver import api, progress as P
from jaxsph.solver.api import compiled, make_run


def _scene():
    return js.pulse(end_time=0.01, moving=False)


def _hlo(fn, p):
    return fn.lower(p).as_text()


def test_a_quiet_program_has_no_callback_and_a_reporting_one_has_one():
    sc = _scene()
    p = js.default_params(sc)
    quiet = jax.jit(make_run(sc))
    rep = P.Reporter(sc.n_steps, 5)
    loud = jax.jit(make_run(sc, progress=rep, first_report=5))
    assert "callback" not in _hlo(quiet, p)
    assert "callback" in _hlo(loud, p)
    assert "callback" not in str(jax.make_jaxpr(make_run(sc))(p))
    # both give the same numbers, bit for bit
    rep.start(lambda d, n: None)
    a, b = quiet(p), loud(p)
    rep.stop()
    np.testing.assert_array_equal(np.asarray(a.final.p), np.asarray(b.final.p))


def test_a_run_that_ends_before_its_first_report_compiles_the_quiet_program():
    sc = _scene()  # 300-odd steps of a 1D pulse: milliseconds
    assert not P.reports_expected(1, js.make_model(sc).pairs.n_pairs, sc.n_steps)
    assert compiled(sc, with_progress=True) is compiled(sc)
    assert compiled(sc).reporter is None
    seen = []
    js.simulate(sc, progress=lambda d, n: seen.append(d))
    assert seen == [0, sc.n_steps]  # start and end, from the host; no callback ran in the program


def test_reports_come_by_time_not_by_step_count(monkeypatch):
    sc = _scene()
    N = sc.n_steps
    p = js.default_params(sc)
    rep = P.Reporter(N, 1)
    run = jax.jit(make_run(sc, progress=rep, first_report=1, chunk=1))
    seen = []
    monkeypatch.setattr(P, "REPORT_INTERVAL_S", 0.0)  # every check is due: a report per step
    rep.start(lambda d, n: seen.append(d))
    jax.block_until_ready(run(p))
    rep.stop()
    assert seen == list(range(0, N + 1))
    seen.clear()
    monkeypatch.setattr(P, "REPORT_INTERVAL_S", 1e6)  # after the first report, the next is past the end
    rep.start(lambda d, n: seen.append(d))
    jax.block_until_ready(run(p))
    rep.stop()
    assert seen == [0, 1]


def test_the_first_report_step_follows_the_estimated_rate():
    # FIRST_REPORT_S at FAST times the measured pair rate
    n_pairs, N = 10_000, 10**9
    k = P.first_report_step(1, n_pairs, N)
    assert k == int(P.FIRST_REPORT_S * P.FAST * P.PAIR_RATE[1] / n_pairs)
    assert P.first_report_step(3, n_pairs, N) < k  # 3D pairs are slower
    assert P.first_report_step(1, n_pairs, 100) == 100


def test_the_time_left_does_not_count_the_compilation(monkeypatch):
    clock = [100.0]
    monkeypatch.setattr("jaxsph.cli.common.time.perf_counter", lambda: clock[0])
    out = io.StringIO()
    pr = Progress(False, delay=0.0, every=0.0, stream=out)
    clock[0] += 140.0  # compiling
    pr.update(0, 1000)  # the run starts
    clock[0] += 1.0
    pr.update(500, 1000)
    line = out.getvalue().strip()
    assert "500/1000" in line and "1 s left" in line and "500/s" in line, line


def test_quiet_and_json_runs_compile_no_progress(monkeypatch, capsys):
    asked = []
    real = api.make_run

    def spy(*a, **k):
        asked.append(k.get("progress"))
        return real(*a, **k)

    monkeypatch.setattr(api, "make_run", spy)
    api._compile.cache_clear()
    api._quiet.cache_clear()
    for extra in (["--json"], ["--quiet"]):
        assert main(["run", "pulse", "--end-time", "0.0031", "--fixed", *extra]) == 0
    capsys.readouterr()
    assert asked and all(a is None for a in asked)


def test_run_reports_the_first_call_and_the_median_of_repeats(capsys):
    assert main(["run", "pulse", "--end-time", "0.002", "--fixed", "--json", "--repeats", "3"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["run_repeats"] == 3 and out["first_run_s"] > 0 and out["run_s"] > 0
    assert main(["run", "pulse", "--end-time", "0.002", "--fixed", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["run_repeats"] == 0 and out["run_s"] == out["first_run_s"]
    with pytest.raises(ValueError, match="repeats"):
        api.simulate_timed(_scene(), repeats=-1)
