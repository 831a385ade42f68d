"""Sweeps: each lane equals the same variant run alone; sharding over two CPU
devices gives one device's numbers; CLI tables."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import jaxsph as js
from jaxsph.cli import main
from jaxsph.metrics import evaluate
from jaxsph.sweeps import sweep

SC = js.propagation(end_time=0.02, moving=False)


@pytest.mark.parametrize("strategy", ["vmap", "sequential", "parallel"])
def test_lanes_equal_single_runs(strategy):
    rows = sweep(SC, courant=[0.02, 0.05, 0.08], alpha=[0.0, 0.05], beta=[0.5], strategy=strategy)
    assert len(rows) == 6
    for r in rows:
        sc = SC.replace(courant=r["courant"], viscosity="monaghan", alpha=r["alpha"], beta=r["beta"])
        alone = evaluate(sc, js.simulate(sc))
        assert r["n_steps"] == sc.n_steps and r["dt"] == pytest.approx(sc.dt, rel=1e-15)
        assert r["eps_pre"] == pytest.approx(alone["eps_pre"], rel=1e-12)
        assert r["rms"] == pytest.approx(alone["rms"], rel=1e-12)


def test_moving_and_symplectic_lanes_end_at_T():
    sc = SC.replace(moving=True, integrator="symplectic")
    rows = sweep(sc, courant=[0.03, 0.07], strategy="vmap")
    for r in rows:
        s = sc.replace(courant=r["courant"])
        assert r["eps_pre"] == pytest.approx(evaluate(s, js.simulate(s))["eps_pre"], rel=1e-11)


def test_shape_changing_variants_are_separate_groups():
    rows = sweep(SC, dx=[0.04, 0.065], kernel=["cubic", "quintic"])
    assert {(r["dx"], r["kernel"]) for r in rows} == {(0.04, "cubic"), (0.04, "quintic"), (0.065, "cubic"),
                                                       (0.065, "quintic")}
    assert len({r["n_particles"] for r in rows}) == 2


def test_bad_values_fail_before_compiling():
    with pytest.raises(ValueError, match="courant"):
        sweep(SC, courant=[0.04, -1.0])
    with pytest.raises(ValueError, match="kernel"):
        sweep(SC, kernel=["cubic", "box"])


def _on_two_devices(code: str):
    """Run ``code`` in a fresh process with two forced host devices; its last stdout line, as JSON."""
    env = dict(os.environ, XLA_FLAGS=(os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=2").strip())
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_sharded_over_two_devices_gives_one_devices_numbers():
    code = (
        "import jax, json\njax.config.update('jax_enable_x64', True)\nimport jaxsph as js\n"
        "from jaxsph.sweeps import sweep\nassert len(jax.devices()) == 2\n"
        "r = sweep(js.propagation(end_time=0.02, moving=False), courant=[0.02, 0.05, 0.06, 0.08], strategy='auto')\n"
        "print(json.dumps([x['eps_pre'] for x in r]))\n"
    )
    sharded = _on_two_devices(code)
    one = [r["eps_pre"] for r in sweep(SC, courant=[0.02, 0.05, 0.06, 0.08], strategy="sequential")]
    # another process and device count: round-off of the longest lane's steps (conftest.roundoff_tol)
    from conftest import roundoff_tol

    np.testing.assert_allclose(sharded, one, rtol=roundoff_tol(SC.replace(courant=0.02).n_steps))


def test_cli_sweep_writes_csv_and_json(tmp_path, capsys):
    rc = main(["sweep", "pulse", "--end-time", "0.004", "--courant", "0.02,0.04", "--alpha", "0,0.1",
               "--out", str(tmp_path), "--json"])
    assert rc == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 4
    csv = (tmp_path / "sweep.csv").read_text().splitlines()
    assert csv[0].startswith("scene,kernel,dx") and len(csv) == 5
    assert json.loads((tmp_path / "sweep.json").read_text()) == rows


def test_cli_sweep_bad_value_exits_2(capsys):
    with pytest.raises(SystemExit) as e:
        main(["sweep", "pulse", "--courant", "0.04,x"])
    assert e.value.code == 2 and "--courant" in capsys.readouterr().err


def test_an_odd_number_of_lanes_is_padded_and_sharded_over_two_devices():
    code = (
        "import jax, json\njax.config.update('jax_enable_x64', True)\nimport jax.numpy as jnp\nimport jaxsph as js\n"
        "from jaxsph.solver.lanes import _shard, _stack\nfrom jaxsph.sweeps import lane_params, sweep\n"
        "assert len(jax.devices()) == 2\n"
        "sc = js.propagation(end_time=0.02, moving=False)\n"
        "p, n = lane_params(sc, [(0.02, 0.0, 0.0), (0.05, 0.0, 0.0), (0.08, 0.0, 0.0)], jnp.float64)\n"
        "sp = _shard(_stack(p), 3)\n"
        "assert sp.alpha.shape == (4,) and len(sp.alpha.sharding.device_set) == 2\n"
        "r = sweep(sc, courant=[0.02, 0.05, 0.08], strategy='vmap')\n"
        "print(json.dumps([[x['courant'], x['eps_pre'], x['strategy']] for x in r]))\n"
    )
    rows = _on_two_devices(code)
    assert [r[0] for r in rows] == [0.02, 0.05, 0.08] and {r[2] for r in rows} == {"vmap"}
    one = [r["eps_pre"] for r in sweep(SC, courant=[0.02, 0.05, 0.08], strategy="sequential")]
    np.testing.assert_allclose([r[1] for r in rows], one, rtol=1e-12)
