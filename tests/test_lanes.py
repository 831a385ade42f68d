"""Lanes of one program: the three strategies give one lane's numbers, the
masked waste of vmapped Courant lanes stays within 25%, the rule picks by
the step counts, and batched gradients equal one-by-one ones to 1e-12."""
import json

import jax.numpy as jnp
import numpy as np
import pytest

import jaxsph as js
from jaxsph.calibration import calibrate, calibrate_starts, value_and_grad, value_and_grad_lanes
from jaxsph.metrics import evaluate
from jaxsph.solver import NO_BAD_STEP, Params, make_run, simulate
from jaxsph.solver.lanes import LaneCost, Program, batches, choose, estimate, makespan, map_lanes
from jaxsph.sweeps import lane_params, lane_programs

SC = js.propagation(end_time=0.02, moving=False)


def test_counted_run_equals_the_static_run_bit_for_bit():
    for sc in (SC.replace(viscosity="monaghan", alpha=0.05, beta=0.5),
               SC.replace(moving=True, integrator="symplectic", courant=0.8)):
        run = make_run(sc, masked=True)
        p = Params(jnp.asarray(sc.alpha), jnp.asarray(sc.beta), jnp.asarray(sc.dt), jnp.asarray(sc.n_steps, jnp.int32))
        r = run(p)
        alone = simulate(sc)
        np.testing.assert_array_equal(np.asarray(r.final.p), np.asarray(alone.final.p))
        assert float(r.t) == pytest.approx(sc.end_time, rel=1e-15)


def test_batched_lanes_of_different_lengths_end_where_each_would_alone():
    courants = [0.02, 0.03, 0.05]
    params, counts = lane_params(SC, [(c, 0.0, 0.0) for c in courants], jnp.float64)
    single, batched = lane_programs(SC)
    out, used, secs, _ = map_lanes(single, batched, params, counts, strategy="vmap")
    assert len(secs) == 3 and all(t > 0 for t in secs)
    assert used == "vmap"
    for c, (e, bad, md, finite) in zip(courants, out):
        sc = SC.replace(courant=c)
        alone = evaluate(sc, simulate(sc))
        assert finite and bad == NO_BAD_STEP
        for k in ("eps_pre", "rms", "linf"):
            assert float(e[k]) == pytest.approx(alone[k], rel=1e-12)
    # the batch took the longest lane's steps: the mask is what stops the shorter lanes at T
    run = make_run(SC, masked=True)
    alone = np.asarray(simulate(SC.replace(courant=courants[2])).final.p)
    masked = np.asarray(run(params[2], jnp.asarray(counts[0], jnp.int32)).final.p)
    past = np.asarray(run(params[2]._replace(n_active=jnp.asarray(counts[0], jnp.int32))).final.p)
    np.testing.assert_allclose(masked, alone, rtol=0, atol=1e-12 * np.abs(alone).max())
    assert np.abs(past - alone).max() > 0.1 * np.abs(alone).max()


def test_batches_keep_masked_steps_within_a_quarter_of_the_useful_ones():
    counts = [SC.replace(courant=c).n_steps for c in (0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08)]
    bs = batches(counts)
    assert sorted(i for b in bs for i in b) == list(range(len(counts)))
    waste = sum(len(b) * counts[b[0]] - sum(counts[i] for i in b) for b in bs)
    assert waste <= 0.25 * sum(counts)
    # one batch of all seven would waste more than the useful work: grouping is what keeps it small
    assert len(counts) * max(counts) - sum(counts) > 0.8 * sum(counts)
    assert batches([100, 100, 100]) == [[0, 1, 2]]  # equal lanes: one batch, nothing masked


def test_makespan_is_greedy_longest_first():
    assert makespan([4, 2, 1.5, 1], 2) == 4.5
    assert makespan([3, 3, 3, 3], 2) == 6
    assert makespan([5, 1], 1) == 6


def test_the_rule_follows_the_measured_costs_and_the_step_counts():
    equal = [1000] * 8
    courant = [4000, 2000, 1333, 1000]
    cpu2 = dict(workers=2, devices=1, platform="cpu")
    # this CPU's costs: threads win on two cores for equal and unequal lanes alike
    assert choose(equal, **cpu2) == "parallel" and choose(courant, **cpu2) == "parallel"
    e = estimate(courant, cost=LaneCost(0.96, 0.9, 1.14, 1.02), **cpu2)
    assert e["sequential"] == sum(courant) and e["parallel"] == pytest.approx(4333 * 1.02)
    # one core: no threads; a batch is cheaper per lane than a lone run for equal lanes...
    assert choose(equal, workers=1, devices=1, platform="cpu") == "vmap"
    # ... but the Courant lanes' batches cost their longest lane: sequential wins there
    cheap = LaneCost(vmap_one_core=0.95, vmap_cores=1.4, vmap_sharded=1.14, parallel=1.02)
    assert choose(courant, workers=1, devices=1, platform="cpu", cost=cheap) == "sequential"
    # a batch that costs less than half a lane per lane beats two threads
    assert choose(equal, cost=LaneCost(0.4, 0.4, 1.14, 1.02), **cpu2) == "vmap"
    # two devices: a sharded batch against two threads, by their measured costs
    two = dict(workers=2, devices=2, platform="cpu")
    assert choose(equal, **two) == "parallel"
    assert choose(equal, cost=LaneCost(0.96, 0.9, 0.9, 1.06), **two) == "vmap"
    # off the CPU, a batch is one program: vmap
    assert choose(equal, workers=2, devices=1, platform="gpu") == "vmap"
    assert choose([1000], **cpu2) == "sequential"


def test_unknown_strategy_is_refused():
    with pytest.raises(ValueError, match="strategy"):
        map_lanes(lambda x: x, None, [1], [1], strategy="fast")
    with pytest.raises(ValueError, match="batched program"):
        map_lanes(lambda x: x, None, [1, 2], [1, 1], strategy="vmap")


@pytest.mark.parametrize("mode", ["forward", pytest.param("reverse", marks=pytest.mark.slow)])
def test_batched_gradients_equal_one_by_one(mode):
    sc = SC.replace(viscosity="monaghan")
    pts = [(0.02, 0.3), (0.08, 0.6), (0.0, 1.0)]
    one = [value_and_grad(sc, a, b, mode=mode) for a, b in pts]
    for strategy in ("vmap", "parallel"):
        out, used = value_and_grad_lanes(sc, pts, mode=mode, strategy=strategy)
        assert used == strategy
        for (v, g), (v1, g1) in zip(out, one):
            assert float(v) == pytest.approx(float(v1), rel=1e-12)
            np.testing.assert_allclose(np.asarray(g), np.asarray(g1), rtol=1e-12)


def test_calibration_from_several_starts_follows_each_start_alone():
    sc = SC.replace(viscosity="monaghan")
    starts = [(0.02, 0.3), (0.1, 1.0)]
    together = calibrate_starts(sc, starts, iterations=4, strategy="vmap")
    for s, c in zip(starts, together):
        alone = calibrate(sc, start=s, iterations=4)
        for r, r1 in zip(c.history, alone.history):
            assert r["alpha"] == pytest.approx(r1["alpha"], rel=1e-11, abs=1e-15)
            assert r["beta"] == pytest.approx(r1["beta"], rel=1e-11)
            assert r["eps_pre"] == pytest.approx(r1["eps_pre"], rel=1e-12)
        assert c.eps_pre < c.eps_pre_start
    with pytest.raises(ValueError, match="start"):
        calibrate_starts(sc, [(0.1, -1.0)])


def test_cli_calibrates_several_starts_and_reports_the_best(capsys):
    from jaxsph.cli import main

    rc = main(["calibrate", "interference", "--end-time", "0.015", "--fixed", "--starts", "0,0.5;0.1,1",
               "--iterations", "3", "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert [s["start"] for s in out["starts"]] == [[0.0, 0.5], [0.1, 1.0]]
    assert out["eps_pre"] == min(s["eps_pre"] for s in out["starts"])
    sc = js.interference(end_time=0.015, moving=False).replace(viscosity="monaghan")
    for s in out["starts"]:
        alone = calibrate(sc, start=tuple(s["start"]), iterations=3)
        assert s["eps_pre"] == pytest.approx(alone.eps_pre, rel=1e-12)
        assert s["alpha"] == pytest.approx(alone.alpha, rel=1e-11, abs=1e-15)


@pytest.mark.parametrize("strategy", ["sequential", "parallel", "vmap"])
def test_a_lanes_time_is_its_compiled_call_and_the_compilation_is_apart(strategy, monkeypatch):
    """Each program is compiled before any lane is timed (so a lane's run_s is the compiled call's,
    as `run` reports it), once per signature; a second sweep of the same group compiles nothing."""
    events = []
    compile0, call0 = Program.compile, Program.__call__

    def compile_(self, *a):
        t = compile0(self, *a)
        events.append(("compile", t > 0))
        return t

    def call_(self, *a):
        events.append(("call", bool(self._exe)))  # whether the executable was there when the lane started
        return call0(self, *a)

    lane_programs.cache_clear()  # fresh programs (another strategy's test may have compiled them)
    monkeypatch.setattr(Program, "compile", compile_)
    monkeypatch.setattr(Program, "__call__", call_)
    sc = js.pulse(end_time=0.002, moving=False)
    rows = js.sweep(sc, courant=[0.04, 0.02], alpha=[0.0, 0.1], strategy=strategy)
    calls = [e for e in events if e[0] == "call"]
    assert calls and all(ready for _, ready in calls)  # no lane's call compiled
    first_call = events.index(calls[0])
    assert any(e == ("compile", True) for e in events[:first_call])  # compiled before the first timed call
    assert all(r["compile_s"] > 0 for r in rows) and len({r["compile_s"] for r in rows}) == 1
    events.clear()
    again = js.sweep(sc, courant=[0.04, 0.02], alpha=[0.0, 0.1], strategy=strategy)
    assert all(r["compile_s"] == 0.0 for r in again)  # the group's program was compiled before
    assert not any(e == ("compile", True) for e in events)
    assert [r["eps_pre"] for r in again] == [r["eps_pre"] for r in rows]  # the same program, bit for bit
