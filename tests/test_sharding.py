"""One scene across devices: with 2 and 4 forced host devices, a sharded run
(particles in slabs of the lattice's axis 0) gives the one-device numbers to
1e-12 — fixed and moving particles, walls, sources and sensors, in the halo
form (2D/3D) and the compiler-partitioned one — a forward-mode gradient
through it equals the unsharded one, the halo form's memory per device falls
as 1/N, and ``jaxsph run --devices`` gives the one-device run's error."""
import subprocess
import sys
import textwrap

import pytest

SCRIPT = textwrap.dedent('''
    import os
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=4").strip()
    import jax, jax.numpy as jnp, numpy as np
    jax.config.update("jax_enable_x64", True)
    import jaxsph as js
    assert len(jax.devices()) == 4
    box = ((-8.0, 7.9), (-8.0, 8.0))  # 160 sites along axis 0: slabs for 2 and 4 devices
    cases = [js.pulse2d(end_time=0.5 / 340, alpha=0.1, beta=0.5, domain=box),
             js.pulse2d(end_time=0.5 / 340, alpha=0.1, beta=0.5, domain=box, moving=True),
             js.propagation(end_time=0.01, alpha=0.05, beta=0.5, sensors=(5.0, 8.0), domain=((-10.0, 89.96),)),
             js.room2d(end_time=0.001, alpha=0.05, beta=0.5, domain=((0.0, 4.75), (0.0, 4.0))),
             js.propagation2d(end_time=0.01, alpha=0.05, beta=0.5, domain=((-10.0, 89.8), (0.0, 2.2)),
                              sensors=((5.0, 1.0), (8.0, 1.0)))]  # 2D halos with a source strip and sensors
    for sc in cases:
        assert js.make_model(sc).lattice.shape[0] % 4 == 0, (sc.name, js.make_model(sc).lattice.shape)
    worst = 0.0
    for sc in cases:
        ref = js.simulate(sc)
        for d in (2, 4):
            r = js.simulate(sc, devices=d)
            for a, b in ((r.final.p, ref.final.p), (r.final.u, ref.final.u), (r.final.x, ref.final.x)):
                s = max(float(np.max(np.abs(np.asarray(b)))), 1e-300)
                worst = max(worst, float(np.max(np.abs(np.asarray(a) - np.asarray(b)))) / s)
            if sc.sensors:
                s = float(np.max(np.abs(np.asarray(ref.records["sensors"]))))
                worst = max(worst, float(np.max(np.abs(np.asarray(r.records["sensors"])
                                                       - np.asarray(ref.records["sensors"])))) / s)
            assert int(r.first_bad_step) == int(ref.first_bad_step)
    # the compiler-partitioned form (halo exchange off) and a 3D slab decomposition
    from jaxsph.solver.tuning import default_tuning
    sc3 = js.pulse3d(end_time=0.1 / 340, alpha=0.1, beta=0.5, domain=((-2.2, 2.1),) + ((-2.2, 2.2),) * 2, moving=True)
    assert js.make_model(sc3).lattice.shape[0] % 4 == 0
    for sc, kw in ((cases[1], dict(tuning=default_tuning(cases[1]).replace(halo_exchange=False))), (sc3, {})):
        ref = js.simulate(sc, **kw)
        r = js.simulate(sc, devices=4, **kw)
        for a, b in ((r.final.p, ref.final.p), (r.final.u, ref.final.u), (r.final.x, ref.final.x)):
            s = max(float(np.max(np.abs(np.asarray(b)))), 1e-300)
            worst = max(worst, float(np.max(np.abs(np.asarray(a) - np.asarray(b)))) / s)
    # memory per device of the halo form (XLA's analysis of the compiled program, no run)
    from jaxsph.solver.api import compiled
    big = js.pulse3d(dx=0.08, h=0.16, end_time=0.1 / 340, alpha=0.1, beta=0.5,
                     domain=((-2.56, 2.48),) + ((-2.56, 2.56),) * 2)
    pb = js.default_params(big)
    temp, hlo = {}, {}
    for d in (1, 4):
        exe = compiled(big, devices=d).fn.lower(pb).compile()
        temp[d], hlo[d] = exe.memory_analysis().temp_size_in_bytes, exe.as_text()
    assert "collective-permute" in hlo[4] and "all-gather" not in hlo[4]
    mem = temp[4] / temp[1]
    # what a 2D rate evaluation sends (open faces, fixed, viscous): u, p/rho^2 and delta rho each
    # way, 6 permutes; the open faces' indicator is the same on every slab and sends nothing
    h2 = compiled(cases[0], devices=4).fn.lower(js.default_params(cases[0])).compile().as_text()
    permutes = h2.count("collective-permute(") + h2.count("collective-permute-start(")
    assert permutes == 6, permutes
    # the command line: a preset's open box widened to share in slabs, the one-device error
    import contextlib, io, json
    from jaxsph.cli import main
    outs = {}
    for d in (None, 4):
        buf, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(err):
            assert main(["run", "pulse2d", "--end-time", "0.001", "--json"] + (["--devices", str(d)] if d else [])) == 0
        outs[d] = json.loads(buf.getvalue())
        if d:
            assert "widened from 169 to 172 sites" in err.getvalue(), err.getvalue()
    assert outs[4]["devices"] == 4 and outs[4]["n_particles"] == 172 * 169
    cli = abs(outs[4]["rms"] - outs[None]["rms"]) / outs[None]["rms"]
    # forward mode through a sharded run
    sc = cases[1]
    p0 = js.default_params(sc)
    def eps(run):
        return lambda a: js.eps_pre(run(p0._replace(alpha=a)).final.p, jnp.zeros(1), 1.0)
    one = jax.jvp(eps(js.make_run(sc)), (p0.alpha,), (jnp.ones(()),))
    two = jax.jvp(eps(js.make_run(sc, devices=2)), (p0.alpha,), (jnp.ones(()),))
    g = abs(float(one[1] - two[1])) / abs(float(one[1]))
    for d, says in ((8, "has 4"), (3, "cannot share")):
        try:
            js.simulate(sc, devices=d)
            raise SystemExit(f"{d} devices accepted")
        except ValueError as e:
            assert says in str(e), str(e)
    print(worst, g, mem, cli)
''')


@pytest.mark.slow
def test_a_sharded_run_equals_one_device():
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    worst, g, mem, cli = (float(v) for v in out.stdout.split()[-4:])
    assert worst < 1e-12 and g < 1e-12
    assert mem < 0.45, mem  # 4 slabs of 16 planes, each padded by 6 a side (the whole box: 64 + 12): measured 0.34
    assert cli < 1e-9, cli  # the widened box's extra planes are past the wave's reach


def test_devices_must_exist():
    import jaxsph as js

    with pytest.raises(ValueError, match="devices: got 0"):
        js.simulate(js.pulse(end_time=0.001), devices=0)
    with pytest.raises(ValueError, match="xla_force_host_platform_device_count"):
        js.simulate(js.pulse(end_time=0.001), devices=64)
