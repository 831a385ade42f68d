"""One scene across devices: with 2 and 4 forced host devices, a sharded run
(particles in slabs of the lattice's axis 0) gives the one-device numbers to
1e-12 — fixed and moving particles, walls, sources and sensors — and a
forward-mode gradient through it equals the unsharded one."""
import subprocess
import sys
import textwrap

import pytest

SCRIPT = textwrap.dedent('''
    import os
    os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=4"
    import jax, jax.numpy as jnp, numpy as np
    jax.config.update("jax_enable_x64", True)
    import jaxsph as js
    assert len(jax.devices()) == 4
    box = ((-8.0, 7.9), (-8.0, 8.0))  # 160 sites along axis 0: slabs for 2 and 4 devices
    cases = [js.pulse2d(end_time=0.5 / 340, alpha=0.1, beta=0.5, domain=box),
             js.pulse2d(end_time=0.5 / 340, alpha=0.1, beta=0.5, domain=box, moving=True),
             js.propagation(end_time=0.01, alpha=0.05, beta=0.5, sensors=(5.0, 8.0), domain=((-10.0, 89.96),)),
             js.room2d(end_time=0.001, alpha=0.05, beta=0.5, domain=((0.0, 4.75), (0.0, 4.0)))]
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
    print(worst, g)
''')


@pytest.mark.slow
def test_a_sharded_run_equals_one_device():
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    worst, g = (float(v) for v in out.stdout.split()[-2:])
    assert worst < 1e-12 and g < 1e-12


def test_devices_must_exist():
    import jaxsph as js

    with pytest.raises(ValueError, match="devices: got 0"):
        js.simulate(js.pulse(end_time=0.001), devices=0)
    with pytest.raises(ValueError, match="xla_force_host_platform_device_count"):
        js.simulate(js.pulse(end_time=0.001), devices=64)
