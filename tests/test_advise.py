"""`jaxsph advise`: the dispersion-based error prediction against real runs, the
search on a reduced scene (its advice, rerun, meets the target, and no verified
candidate that meets it is faster), the JSON's command, exit 3."""
import json
import shlex

import numpy as np
import pytest

from jaxsph import scene as S
from jaxsph.advise import Candidate, Space, advise, candidates, predicted_error, prediction_basis
from jaxsph.advise.predict import _compile_and_time, _errors, _offsets, _size
from jaxsph.cli import main
from jaxsph.metrics import evaluate
from jaxsph.solver import simulate

# a reduced scene: the propagation preset over a tenth of its run, fixed particles, cubic, symplectic
BASE = S.propagation(end_time=0.025, snapshots=())
SMALL = Space(dx_factors=(1.0, 2.0, 4.0, 8.0), ratios=(2.0, 3.0), kernels=("cubic",), integrators=("symplectic",),
              courant_fractions=(0.8, 0.97), motions=(False,), dtypes=("float64",))
SMALL_ARGS = ["--end-time", "0.025", "--kernels", "cubic", "--integrators", "symplectic", "--motion", "fixed",
              "--precisions", "float64", "--dx-factors", "1,2,4,8", "--ratios", "2,3", "--courant-fractions", "0.8,0.97",
              "--repeats", "2", "--quiet"]


def _rms(scene):
    _, _, res, _ = _compile_and_time(scene, 1)
    return _errors(scene, res)["rms"]


@pytest.mark.parametrize("preset,cases", [
    # driven waves: the long-wave lattice-sum error (h/dx = 2.25, 3.25), the front, the time step near its limit
    ("propagation", [(0.04, 2.25, "symplectic", 0.5), (0.04, 3.25, "symplectic", 0.5),
                     (0.16, 2.0, "symplectic", 1.5), (0.32, 2.0, "symplectic", 1.874)]),
    ("interference", [(0.08, 3.0, "liu", 0.04), (0.16, 2.0, "symplectic", 1.874)]),
    # an initial pulse: its spectrum advanced by the step
    ("pulse", [(0.04, 3.0, "symplectic", 1.0), (0.08, 2.0, "liu", 0.04)]),
])
def test_the_uncalibrated_prediction_is_within_a_third_of_real_runs(preset, cases):
    base = S.PRESETS[preset](snapshots=(), moving=False)
    basis = prediction_basis(base)
    for dx, ratio, integ, C in cases:
        c = Candidate(dx, ratio, "cubic", integ, C, False, "float64")
        measured, predicted = _rms(c.scene(base)), predicted_error(base, c, basis)
        assert 0.75 < measured / predicted < 1.33, (c.label(), measured, predicted)


def test_the_prediction_ranks_what_the_lattice_and_the_step_change():
    """Measured: h/dx = 2.25 is 2.8x worse than 3.25 (the lattice sums), and the
    symplectic step near its limit cancels the kernel's slowdown (C = 1.874 is
    1.7x better than C = 1.5 at dx = 0.16).  The prediction must see both."""
    base = S.propagation(snapshots=(), moving=False)
    basis = prediction_basis(base)
    pred = lambda *a: predicted_error(base, Candidate(*a, False, "float64"), basis)  # noqa: E731
    assert pred(0.04, 2.25, "cubic", "liu", 0.04) > 2 * pred(0.04, 3.25, "cubic", "liu", 0.04)
    assert pred(0.16, 2.0, "cubic", "symplectic", 1.5) > 1.5 * pred(0.16, 2.0, "cubic", "symplectic", 1.874)


def test_candidates_cover_the_space_and_leave_out_invalid_scenes():
    cs = candidates(BASE, SMALL)
    assert len(cs) == 4 * 2 * 2  # every dx, h/dx and Courant fraction is a valid scene here
    assert {c.dx for c in cs} == {0.04, 0.08, 0.16, 0.32}
    huge = Space(dx_factors=(1.0, 2000.0), ratios=(2.0,), kernels=("cubic",), integrators=("symplectic",),
                 courant_fractions=(0.5,), motions=(False,), dtypes=("float64",))
    assert {c.dx for c in candidates(BASE, huge)} == {0.04}  # a support wider than the domain is refused


def test_advice_on_a_reduced_scene_meets_its_target_and_nothing_verified_beats_it(capsys):
    target = 0.1
    assert main(["advise", "propagation", "--rms", str(target), *SMALL_ARGS, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["met"] and out["winner"]["rms"] <= target
    # the command reproduces the winner, to round-off
    argv = shlex.split(out["command"])
    assert argv[:3] == ["jaxsph", "run", "propagation"]
    assert main(argv[1:] + ["--json"]) == 0
    rerun = json.loads(capsys.readouterr().out)
    assert rerun["rms"] <= target and abs(rerun["rms"] - out["winner"]["rms"]) < 1e-12
    # no verified candidate that meets the target ran faster (times taken together, interleaved)
    meets = [r for r in out["verified"] if r["rms"] is not None and r["rms"] <= target]
    assert min(r["run_s"] for r in meets) == out["winner"]["run_s"]
    assert [r["run_s"] for r in out["runners_up"]] == sorted(r["run_s"] for r in out["runners_up"])
    assert out["prediction_error"]["error_median"] is not None


def test_a_target_out_of_reach_exits_3_naming_the_best_found(capsys):
    rc = main(["advise", "propagation", "--rms", "1e-4", *SMALL_ARGS, "--dx-factors", "4,8", "--ratios", "2",
               "--courant-fractions", "0.9", "--max-verify", "2"])
    out, err = capsys.readouterr()
    assert rc == 3
    assert "no candidate in the searched ranges reaches rms <= 0.0001" in out
    assert "the best found has rms" in err


@pytest.mark.slow
def test_the_search_finds_nearly_the_least_work_that_meets_the_target():
    """Brute force over the reduced space: every candidate run for real.  The
    search's verified candidates that meet the target include one whose work
    (particle-steps times pair offsets, the cost model's own measure, free of
    timing noise) is within 1.5x of the least work among all that meet it.
    (Which of them wins is then the measured time's choice, tested in the
    default suite: on a loaded machine a little more work can time faster.)"""
    target = 0.1
    adv = advise(BASE, target, "rms", SMALL, repeats=2)
    work = lambda c: np.prod(_size(BASE, c)) * _offsets(c, 1)  # noqa: E731
    meeting = [c for c in candidates(BASE, SMALL) if _rms(c.scene(BASE)) <= target]
    assert adv.met and meeting
    found = [v.candidate for v in (adv.winner, *adv.runners_up)]
    assert min(work(c) for c in found) <= 1.5 * min(work(c) for c in meeting)


@pytest.mark.slow
def test_eps_pre_targets_follow_the_particle_count():
    adv = advise(BASE, 2e-4, "eps_pre", SMALL, repeats=1)
    assert adv.met and adv.winner.eps_pre <= 2e-4
    sc = adv.winner.candidate.scene(BASE)
    assert abs(evaluate(sc, simulate(sc))["eps_pre"] - adv.winner.eps_pre) < 1e-12


def test_the_cost_model_fits_a_pair_per_path_and_knows_which_path_a_candidate_takes(monkeypatch):
    """2D at h/dx = 1.5 and 2 (12 and 24 offsets: unrolled) and 3 (56: the loop, in blocks): the
    model's path is the program's (default_tuning), and from run times that
    cost a pair differently on the two paths the fit recovers both costs
    (a model with one cost a pair could not: its residual is 10% of a run)."""
    from jaxsph.advise import fit_cost_model
    from jaxsph.advise import predict as P
    from jaxsph.solver.tuning import default_tuning

    base = S.mode2d(end_time=0.002)
    space = Space(dx_factors=(1.0, 2.0, 4.0), ratios=(1.5, 2.0, 3.0), kernels=("cubic",), integrators=("symplectic",),
                  courant_fractions=(0.5,), motions=(False,), dtypes=("float64",))
    for c in candidates(base, space):
        assert P._looped(c, 2) == (not default_tuning(c.scene(base)).unrolled_offsets), c.label()
    truth = (2e-4, 3e-9, 1e-9, 4e-9)  # t_call, a particle-step, a pair unrolled, a pair in the loop

    def timed(scene, repeats):
        c = Candidate(scene.dx, round(scene.h / scene.dx, 9), scene.kernel, scene.integrator, scene.courant, False,
                      "float64")
        n, steps = P._size(base, c)
        b = truth[3] if P._looped(c, 2) else truth[2]
        return None, None, None, truth[0] + steps * n * (truth[1] + b * P._offsets(c, 2))

    monkeypatch.setattr(P, "_compile_and_time", timed)
    model, rows = fit_cost_model(base, space)
    assert {P._looped(Candidate(r["dx"], r["h_over_dx"], "cubic", "symplectic", r["courant"], False, "float64"), 2)
            for r in rows} == {False, True}
    np.testing.assert_allclose(model.coef[(False, "float64")], truth, rtol=1e-6)
    for c in candidates(base, space):
        n, steps = P._size(base, c)
        b = truth[3] if P._looped(c, 2) else truth[2]
        assert model.predict(base, c, n, steps) == pytest.approx(truth[0] + steps * n * (truth[1] + b * _offsets(c, 2)),
                                                                 rel=1e-6)
