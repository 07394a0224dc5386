"""A magnet carried with the sensor (BROAD trial 33, issue 14): the measured path of its
arrival and departure in the model, and the fit that reads it off a recording."""

import dataclasses

import numpy as np
import pytest

from synthcap.errors import ConfigError
from synthcap.imu.broad import load_trial
from synthcap.imu.broad_check import simulated_readings
from synthcap.imu.config import CarriedMagnet, FieldGradientConfig
from synthcap.imu.ideal import SiteSplines
from synthcap.imu.magnetic import carried_field
from synthcap.imu.presets import config_from_dict
from synthcap.imu.sensor_fit import fit_carried_magnet, fitted_preset, sensor_trajectory
from test_imu_support import MOCAP

PLATEAU = np.array([-0.06, -0.015, 0.6])
# brought in along the sensor's x axis first, then settling along z; taken off fast (a.u.)
PATH = ((40.0, 0, 0, 0), (40.8, 0.4, -0.1, 0.1), (41.6, 0.3, -0.1, 0.1), (42.6, 0.1, -0.2, 0.55),
        (43.0, *PLATEAU), (90.0, *PLATEAU), (90.4, 0.3, 0.0, 0.5), (90.8, 0, 0, 0))  # fmt: skip


def known_path() -> CarriedMagnet:
    keys = np.array(PATH)
    return CarriedMagnet(tuple(PLATEAU), 40.5, 90.6, path_s=tuple(keys[:, 0]), path_au=tuple(keys[:, 1:].ravel()))


def test_path_is_interpolated_and_validated():
    t = np.arange(38.0, 93.0, 0.01)
    f = carried_field(t, 2, (known_path(),))
    keys = np.array(PATH)
    for d in range(3):
        np.testing.assert_allclose(f[:, 1, d], np.interp(t, keys[:, 0], keys[:, 1 + d]), atol=1e-12)
    assert np.all(f[(t < 40.0) | (t > 90.8)] == 0.0)
    np.testing.assert_allclose(f[(t > 43.0) & (t < 90.0), 0], np.broadcast_to(PLATEAU, f[(t > 43.0) & (t < 90.0), 0].shape))
    with pytest.raises(ConfigError, match="3 values per"):
        config_from_dict({"carried_magnets": [{"path_s": [1.0, 2.0], "path_au": [0.0, 0.0, 0.1]}]}, "x.toml")
    with pytest.raises(ConfigError, match="increase"):
        config_from_dict({"carried_magnets": [{"path_s": [2.0, 1.0], "path_au": [0.0] * 6}]}, "x.toml")


@pytest.fixture(scope="module")
def attached():
    """70 s of BROAD's attached-magnet trial: rest, the magnet brought near (40-43.5 s), the
    hand-held motion from 46 s (its real magnet is replaced by the known path below)."""
    path = MOCAP.parent / "broad" / "33_disturbed_attached_magnet_2cm.hdf5"
    if not path.exists():
        pytest.skip("../shared/broad not here")
    return load_trial(path).sliced(0.0, 100.0)


def test_carried_magnet_fit_reads_back_the_simulated_path(attached):
    # the simulator driven by the trial's motion with the measured magnetometer (noise,
    # latency, its own rate, calibration residual) and the known path, in a uniform field
    # (the slice's room fit is not the subject: its real magnet leaves too little of it);
    # the fit gets the simulated magnetometer and the motion
    fitted = fitted_preset(attached)
    preset = dataclasses.replace(fitted, carried_magnets=(known_path(),), field_gradient=FieldGradientConfig(), dipoles=())
    out, truth = simulated_readings(attached, seed=0, preset=preset)
    b = fitted.earth_field.magnitude_uT
    sim = dataclasses.replace(attached, mag=out.magnetometer[:, 0] * b, quat=truth)
    m = fitted.magnetometer
    t = np.arange(sim.num_samples) / sim.fs
    read = SiteSplines(sensor_trajectory(sim)).orientations(t - m.delay_s - 0.5 / m.rate_hz)[:, 0]
    est = fit_carried_magnet(sim, read, fitted.earth_field, m.delay_s)
    np.testing.assert_allclose(est.field_au, PLATEAU, atol=0.01)  # the calibration residual's few % of b
    grid = np.arange(39.0, 92.0, 0.01)
    error = carried_field(grid, 1, (est,))[:, 0] - carried_field(grid, 1, (known_path(),))[:, 0]
    # the 5 Hz low-pass rounds the path's corners: within 0.03 a.u. (1.5 uT) in RMS
    assert np.sqrt(np.mean(np.sum(error**2, axis=-1))) < 0.03
    assert est.path_s[0] == pytest.approx(40.0, abs=0.15) and est.path_s[-1] == pytest.approx(90.8, abs=0.15)
