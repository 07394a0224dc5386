"""The inertial sensors' measured axes and motion bias (issue 14's BROAD sim/real ratios):
each mechanism against its parameters, the fits that read them off a recording, and the
motion activity that applies the motion bias."""

import dataclasses

import numpy as np
import pytest

from synthcap.imu.broad import load_trial, optical_trajectory
from synthcap.imu.broad_check import simulated_readings
from synthcap.imu.config import InertialSensorConfig
from synthcap.imu.ideal import SiteSplines
from synthcap.imu.noise import MOTION_TAU_S, corrupt_inertial, motion_activity
from synthcap.imu.sensor_fit import (
    OPTICAL_CUTOFF_HZ, fit_axes, fit_motion_bias, fitted_preset, rest_field, sensor_trajectory, still_samples,
)
from test_imu_support import MOCAP

FS = 200.0
K = np.array([[1.01, 0.004, -0.002], [-0.003, 0.995, 0.006], [0.001, -0.005, 1.004]])


def test_known_axes_matrix_is_applied():
    x = np.random.default_rng(0).normal(0.0, 2.0, (500, 2, 3))
    y = corrupt_inertial(x, InertialSensorConfig(matrix=tuple(K.ravel())), FS, np.random.default_rng(1))
    np.testing.assert_allclose(y, np.einsum("ij,nsj->nsi", K, x), atol=1e-12)
    with pytest.raises(ValueError, match="9 values"):
        InertialSensorConfig(matrix=(1.0, 0.0))


def test_motion_bias_follows_the_activity():
    n = int(20 * FS)
    rate = np.zeros((n, 1, 3))
    rate[int(5 * FS) : int(12 * FS), 0, 2] = 1.0  # turns from 5 s to 12 s
    force = np.tile([0.0, 0.0, 9.81], (n, 1, 1))
    u = motion_activity(rate, force, FS)[:, 0]
    assert u[: int(5 * FS)].max() == 0.0
    assert u[int(5 * FS) + int(MOTION_TAU_S * FS)] == pytest.approx(1 - np.exp(-1), abs=0.02)  # first-order, tau
    assert u[int(12 * FS) - 1] > 0.99 and u[-1] < 0.01
    shift = (0.002, -0.001, 0.003)
    cfg = InertialSensorConfig(motion_bias=shift)
    y = corrupt_inertial(rate, cfg, FS, np.random.default_rng(0), motion_activity(rate, force, FS))
    np.testing.assert_allclose(y - rate, u[:, None, None] * np.asarray(shift), atol=1e-12)
    spread = InertialSensorConfig(motion_bias_sd=0.01)
    moving = np.ones((10, 4000, 3))
    draws = corrupt_inertial(np.zeros_like(moving), spread, FS, np.random.default_rng(3), np.ones((10, 4000)))[0]
    assert draws.std() == pytest.approx(0.01, rel=0.05)  # one draw per sensor and axis


def test_axes_fit_reads_back_a_known_matrix_and_bias():
    rng = np.random.default_rng(4)
    t = np.arange(int(60 * FS)) / FS
    ideal = np.stack([np.sin(0.7 * t), np.cos(0.4 * t + 1), 0.5 * np.sin(0.25 * t + 2)], axis=1) * 9.0
    bias = np.array([0.05, -0.02, 0.03])
    readings = ideal @ K.T + bias + rng.normal(0.0, 0.02, ideal.shape)
    m, b = fit_axes(readings, ideal, np.ones(len(t), bool), FS)
    np.testing.assert_allclose(m, K, atol=2e-3)  # ridge towards I costs a little
    np.testing.assert_allclose(b, bias, atol=5e-3)


@pytest.fixture(scope="module")
def swing():
    """75 s of BROAD's fast translation trial (10 s of rest, then the hand-held swing)."""
    path = MOCAP.parent / "broad" / "16_undisturbed_fast_translation_B.hdf5"
    if not path.exists():
        pytest.skip("../shared/broad not here")
    return load_trial(path).sliced(25.0, 100.0)


@pytest.mark.parametrize("shift", [(0.002, -0.001, 0.0015), (0.0, 0.0, 0.0)])
def test_motion_bias_fit_reads_back_the_simulated_one(swing, shift):
    # the simulator driven by the trial's optical motion, with a known axes matrix, rest bias
    # and motion bias, and the white noise measured on the trial (no bias wander: the test
    # is of the fit, handed the rest bias); the fit gets the simulated gyro and the motion,
    # with the optical system losing the sensor for 0.5 s at 56 s (a window's end: that
    # window is left out)
    fitted = fitted_preset(swing)
    gyro = dataclasses.replace(fitted.gyroscope, matrix=tuple(K.ravel()), motion_bias=shift, bias_instability=0.0)
    out, truth = simulated_readings(swing, seed=0, preset=dataclasses.replace(fitted, gyroscope=gyro))
    t = np.arange(swing.num_samples) / swing.fs
    lost = (t > 31.0) & (t < 31.5)
    sim = dataclasses.replace(swing, gyro=out.gyro[:, 0], quat=np.where(lost[:, None], np.nan, truth))
    splines = SiteSplines(optical_trajectory(sim, OPTICAL_CUTOFF_HZ))
    est = fit_motion_bias(sim, splines, fitted.earth_field, gyro.delay_s, K, np.asarray(gyro.bias))
    # white noise of 1e-4 rad/s/sqrt(Hz) averages to 1.3e-5 rad/s over the minute of motion
    np.testing.assert_allclose(est, shift, atol=5e-5)


def test_motion_activity_at_rest_comes_from_the_sensor_not_the_optical_jitter():
    # BROAD trial 07 lies still for 24 s before its fast rotations: its accelerometer never
    # leaves g by the motion threshold there, but the optical position's jitter, twice
    # differentiated, does; the sensor's trajectory holds the pose where the readings say
    # it lies still, so the simulated motion bias is not applied at rest
    path = MOCAP.parent / "broad" / "07_undisturbed_fast_rotation_B.hdf5"
    if not path.exists():
        pytest.skip("../shared/broad not here")
    trial = load_trial(path).sliced(0.0, 40.0)
    still = still_samples(trial)
    rest = np.arange(trial.num_samples)[trial.rest_slices()[0]]
    assert still[rest].mean() > 0.95 and not np.any(still & trial.movement)
    t = np.arange(trial.num_samples) / trial.fs
    earth = rest_field(trial)

    def activity(traj):
        ideal = SiteSplines(traj).sample(t, earth)
        return motion_activity(ideal.angular_rate, ideal.specific_force, trial.fs)[:, 0], ideal

    held, ideal = activity(sensor_trajectory(trial))
    jittery, _ = activity(optical_trajectory(trial, OPTICAL_CUTOFF_HZ))
    real = motion_activity((trial.gyro - trial.gyro[rest].mean(axis=0))[:, None], trial.acc[:, None], trial.fs)[:, 0]
    assert real[rest].mean() < 0.01 and held[rest].mean() < 0.01 and jittery[rest].mean() > 0.1
    assert np.abs(held - real)[trial.movement].mean() < 0.02  # in motion the simulated activity is the sensor's
    inner = rest[int(trial.fs) : -int(trial.fs)]  # the held pose's rate is zero away from the stretch's ends
    assert np.abs(ideal.angular_rate[inner, 0]).max() < 1e-6
