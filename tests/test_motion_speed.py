"""The fast simulation path: vmapped Monte-Carlo sensor draws equal the per-seed draws, a second
simulation of the same shapes compiles nothing, and the block text writer writes what
``numpy.savetxt`` writes."""

import io as _io

import jax
import jax.random as jr
import numpy as np
from jax import monitoring

from jaxnav import ins
from jaxnav.io import _table


def _short_truth():
    traj = ins.scenario("circle")
    return traj, ins.simulate_truth(traj, 20.0, duration=12.0)


def test_vmapped_sensor_draws_equal_the_per_seed_draws():
    traj, truth = _short_truth()
    spec = ins.imu_preset("adis16405-calibrated")
    keys = jr.split(jr.key(7), 3)
    imu, rtk = ins.simulate_sensor_draws(keys, truth, spec, imu_rate=20.0, gnss_rate=2.0)
    assert imu.dtheta.shape == (3,) + truth.dtheta.shape
    for r in range(3):
        ds = ins.simulate_dataset(keys[r], traj, spec, imu_rate=20.0, gnss_rate=2.0, truth=truth)
        np.testing.assert_allclose(
            np.asarray(imu.dtheta[r]), np.asarray(ds.imu.dtheta), rtol=1e-13, atol=1e-17
        )
        np.testing.assert_allclose(np.asarray(imu.dvel[r]), np.asarray(ds.imu.dvel), rtol=1e-13, atol=1e-17)
        np.testing.assert_allclose(np.asarray(rtk.pos[r]), np.asarray(ds.rtk.pos), rtol=1e-14)
    # different seeds, different draws
    assert not np.allclose(np.asarray(imu.dtheta[0]), np.asarray(imu.dtheta[1]))


def test_second_simulation_compiles_nothing():
    traj = ins.scenario("uav")
    jax.block_until_ready(ins.simulate_truth(traj, 20.0, duration=6.0).pos)
    compiles = []

    def listen(name, duration, **kw):
        if "backend_compile" in name:
            compiles.append(duration)

    monitoring.register_event_duration_secs_listener(listen)
    try:
        jax.block_until_ready(ins.simulate_truth(traj, 20.0, duration=6.0).pos)
    finally:
        monitoring.clear_event_listeners()
    assert compiles == []


def test_block_writer_writes_what_savetxt_writes(tmp_path):
    rng = np.random.default_rng(0)
    for fmt, cols in (("%.9f", 7), (["%.3f", "%.12e", "%.0f"], 3)):
        data = rng.normal(size=(40000 + 17, cols)) * 1e4
        path = _table.write_numeric(tmp_path / "a.txt", data, fmt)
        ref = _io.StringIO()
        np.savetxt(ref, data, fmt=fmt, delimiter=" ")
        assert path.read_text() == ref.getvalue()
