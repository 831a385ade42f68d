"""The map on a Dask cluster: a LocalCluster of two worker processes gives the
local rows to 1e-12, and a worker killed in the middle of the map loses no
finished row: the scheduler reruns its task on the other worker."""
import json
import os
import signal

import pytest

from jaxsph import viscosity_map as vm

distributed = pytest.importorskip("distributed")

BASE = ("propagation", {"end_time": 0.03, "domain": ((-10.0, 30.0),), "error_region": (0.0, 30.0)})
GRID = vm.MapGrid.of(dx=(0.24, 0.32, 0.4), h_ratio=(3.25,))


@pytest.mark.slow
def test_the_map_on_a_cluster_equals_the_local_map_and_survives_a_killed_worker(tmp_path):
    local = vm.viscosity_map(BASE, GRID)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=40) as cluster, distributed.Client(cluster) as client:
        killed = []

        def kill_one(done, total):
            if done == 1 and not killed:  # a row is in: kill a worker that is busy with another point
                busy = [w for w, tasks in client.processing().items() if tasks]
                victim = busy[0] if busy else list(client.scheduler_info()["workers"])[0]
                pid = client.run(os.getpid, workers=[victim])[victim]
                killed.append(victim)
                os.kill(pid, signal.SIGKILL)  # as a machine lost mid-task

        journal = tmp_path / "points.jsonl"
        rows = vm.viscosity_map(BASE, GRID, journal=journal, client=client, progress=kill_one)
    assert killed
    for a, b in zip(rows, local):
        for k in ("alpha_star", "eps_star", "eps_zero", "gain", "alpha_uncertainty", "beta_sensitivity"):
            assert a[k] == pytest.approx(b[k], rel=1e-12, abs=1e-300), k
    lines = [json.loads(x) for x in journal.read_text().splitlines() if x.strip()]
    keys = [x["key"] for x in lines if "key" in x]
    assert len(keys) == len(set(keys)) == 3  # every point once, none lost


@pytest.mark.slow
def test_a_sweep_on_a_cluster_equals_the_local_sweep_and_survives_a_killed_worker(tmp_path, capsys):
    """Each group's lanes are cut into a task per worker; a worker killed once a task is in loses
    no finished row (the scheduler reruns its task), the rows are the local sweep's to 1e-12,
    through the library and through `jaxsph sweep --cluster`."""
    import jaxsph as js
    from jaxsph.cli import main

    sc = js.propagation(end_time=0.03, domain=((-10.0, 30.0),), error_region=(0.0, 30.0), moving=False, h=0.8)
    kw = dict(dx=(0.24, 0.32), courant=(0.04, 0.06), alpha=(0.0, 0.05))
    local = js.sweep(sc, strategy="sequential", **kw)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=40) as cluster, distributed.Client(cluster) as client:
        killed = []

        def kill_one(done, total):
            if done < total and not killed:  # a task is in: kill a worker that is busy with another
                busy = [w for w, tasks in client.processing().items() if tasks]
                victim = busy[0] if busy else list(client.scheduler_info()["workers"])[0]
                pid = client.run(os.getpid, workers=[victim])[victim]
                killed.append(victim)
                os.kill(pid, signal.SIGKILL)

        rows = js.sweep(sc, strategy="sequential", client=client, progress=kill_one, **kw)
        assert killed and len(rows) == len(local) == 8
        for a, b in zip(rows, local):
            assert (a["dx"], a["courant"], a["alpha"]) == (b["dx"], b["courant"], b["alpha"])
            for k in ("eps_pre", "rms", "l2_rel", "linf"):
                assert a[k] == pytest.approx(b[k], rel=1e-12), k
        # the command line, on the same scheduler
        toml = tmp_path / "s.toml"
        toml.write_text('preset = "propagation"\nend_time = 0.03\ndomain = [[-10.0, 30.0]]\nerror_region = [0.0, 30.0]\n'
                        'moving = false\n')
        assert main(["sweep", str(toml), "--dx", "0.24,0.32", "--h", str(sc.h), "--courant", "0.04,0.06",
                     "--alpha", "0,0.05", "--strategy", "sequential", "--cluster", cluster.scheduler_address,
                     "--json"]) == 0
        cli_rows = json.loads(capsys.readouterr().out)
    for a, b in zip(cli_rows, local):
        assert a["eps_pre"] == pytest.approx(b["eps_pre"], rel=1e-12)
