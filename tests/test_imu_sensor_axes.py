"""The inertial sensors' measured axes and motion bias (issue 14's BROAD sim/real ratios):
each mechanism against its parameters, the fits that read them off a recording, and the
motion activity that applies the motion bias."""

import dataclasses

import numpy as np
import pytest

from scipy.signal import butter, sosfiltfilt

from synthcap import rotations
from synthcap.imu.broad import load_trial, optical_trajectory
from synthcap.imu.broad_check import simulated_readings
from synthcap.imu.config import InertialSensorConfig
from synthcap.imu.ideal import SiteSplines
from synthcap.imu.noise import MOTION_TAU_S, corrupt_inertial, motion_activity
from synthcap.imu.sensor_fit import (
    OPTICAL_CUTOFF_HZ, fit_axes, fit_motion_bias, fitted_preset, rest_field, sensor_trajectory, still_samples,
    strapdown_drift,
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
    # with the optical system losing the sensor for 0.5 s at 56 s (the steps near it are left
    # out and the drift's run starts again after it)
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


def optical_noise(n: int, fs: float, rms_rad: float, seed: int) -> np.ndarray:
    """``(n, 3)`` rad: white noise low-passed at 5 Hz, ``rms_rad`` per axis: an optical
    orientation's error, correlated over a few of its frames."""
    sos = butter(2, 5.0 / (0.5 * fs), output="sos")
    noise = sosfiltfilt(sos, np.random.default_rng(seed).standard_normal((n, 3)), axis=0)
    return noise * rms_rad / noise.std(axis=0)


def test_motion_bias_fit_sees_through_the_optical_noise(swing):
    # the real optical pose differs from the gyro's strapdown by 0.06-0.25 deg over 0.1 s (its
    # noise and bandwidth); with 0.2 deg of such noise on the simulated truth, the drift of 10 s
    # windows scatters by about its size and changes sign from window to window, while the
    # fit over the whole drift trajectory still reads the simulated motion bias back
    fitted = fitted_preset(swing)
    shift = (0.0004, -0.0006, 0.0003)  # rad/s: 0.02-0.03 deg/s, as on the real trials
    gyro = dataclasses.replace(fitted.gyroscope, motion_bias=shift, bias_instability=0.0)
    out, truth = simulated_readings(swing, seed=1, preset=dataclasses.replace(fitted, gyroscope=gyro))
    noisy = rotations.multiply(rotations.from_axis_angle(optical_noise(swing.num_samples, swing.fs, np.radians(0.2), 2)), truth)
    sim = dataclasses.replace(swing, gyro=out.gyro[:, 0], quat=noisy)
    splines = SiteSplines(optical_trajectory(sim, OPTICAL_CUTOFF_HZ))
    matrix = np.asarray(gyro.matrix).reshape(3, 3)
    est = fit_motion_bias(sim, splines, fitted.earth_field, gyro.delay_s, matrix, np.asarray(gyro.bias))
    np.testing.assert_allclose(est, shift, atol=6e-5)
    drift = strapdown_drift(sim, splines, fitted.earth_field, gyro.delay_s, matrix, np.asarray(gyro.bias))
    windows = drift.error[::20]  # every 10 s
    model = np.einsum("kij,j->ki", drift.design[::20], np.linalg.solve(matrix, shift))
    scatter = np.diff(windows - model, axis=0)  # each window's drift less the bias's
    assert np.sqrt(np.mean(scatter**2)) > np.radians(0.15)
    assert np.mean(np.sign(scatter[1:]) != np.sign(scatter[:-1])) > 0.3


def test_real_drift_in_motion_is_a_constant_bias_under_the_optical_noise():
    # BROAD trial 07 (fast rotation), its real gyro against its optical orientation: over one
    # 0.5 s step the two already differ by more than 0.1 deg RMS per axis (the gyro's noise
    # integrates to 0.003 deg, its bias in motion to 0.03 deg); with the fitted constant bias
    # in motion removed the drift trajectory stays within 0.35 deg RMS of zero over the two
    # minutes of motion (it had accumulated 4 deg), and what is left does not accumulate:
    # consecutive 10 s windows' drifts are anti-correlated
    path = MOCAP.parent / "broad" / "07_undisturbed_fast_rotation_B.hdf5"
    if not path.exists():
        pytest.skip("../shared/broad not here")
    trial = load_trial(path)
    preset = fitted_preset(trial)
    gyro = preset.gyroscope
    matrix = np.asarray(gyro.matrix).reshape(3, 3)
    splines = SiteSplines(sensor_trajectory(trial))
    drift = strapdown_drift(trial, splines, preset.earth_field, gyro.delay_s, matrix, np.asarray(gyro.bias))
    assert np.unique(drift.run).size == 1  # no optical gap in this trial's movement phase
    steps = np.diff(drift.error, axis=0)
    assert np.sqrt(np.mean(steps**2, axis=0)).min() > np.radians(0.1)
    assert np.linalg.norm(drift.error[-1]) > np.radians(3.0)
    residual = drift.error - np.einsum("kij,j->ki", drift.design, np.linalg.solve(matrix, gyro.motion_bias))
    residual -= residual.mean(axis=0)
    assert np.sqrt(np.mean(residual**2)) < np.radians(0.35)
    windows = np.diff(residual[::20], axis=0)
    assert np.mean([np.corrcoef(windows[:-1, k], windows[1:, k])[0, 1] for k in range(3)]) < 0.0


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
