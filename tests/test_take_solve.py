"""The IMU solve of whole takes written by the project: exact recovery, a noisy xsens take,
streaming = batch, dropouts and NaN, the performer's skeleton, the prior, bad input."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from synthcap import rotations
from synthcap.data.hdf5_take import read_take, write_take
from synthcap.data.sample import Take, select_joints
from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer, load_take_motion
from synthcap.errors import ConfigError, InputFormatError
from synthcap.imu.readings import ImuCalibration
from synthcap.motion.joint_sets import IMU_NAMES, TC21, TC21_PARENTS
from synthcap.solve import load_prior, save_prior
from synthcap.solve.solved_imu import SENSOR_JOINTS, SOLVED_CHAINS, solved_pose, spread_chains
from synthcap.solve.take_solve import (
    TakeSolveConfig, TakeSolveStream, fit_take_prior, performer_body, performer_skeleton, solve_take,
)

SMALL = dict(rig="human36m", width=40, height_px=32, detector="none", occlusion="labels")
LEGS = [TC21.index(n) for n in ("RightUpLeg", "RightLeg", "RightFoot", "LeftUpLeg", "LeftLeg", "LeftFoot")]


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _write(folder: Path, spec: TakeSpec) -> Path:
    path = folder / f"{spec.name}.h5"
    with TakeSynthesizer(spec) as synth:
        write_take(path, synth)
    return path


@pytest.fixture(scope="module")
def takes(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("solve_takes")
    return {
        "ideal": _write(folder, TakeSpec("ideal", "procedural:walk?seconds=3", 3, imu_preset="ideal", frames=(0, 90), **SMALL)),
        "xsens": _write(folder, TakeSpec("xsens", "procedural:random?seconds=3&seed=5", 4, imu_preset="xsens",
                                         frames=(0, 120), **SMALL)),
    }


def _mpjpe_mm(joints: np.ndarray, take: Take, joint_set: str = "tc17") -> float:
    truth = select_joints(np.asarray(take.joints), joint_set, root_relative=True)
    return float(np.nanmean(np.linalg.norm(select_joints(joints, joint_set) - truth, axis=-1)) * 1000.0)


def _exact_take(take: Take) -> tuple[Take, np.ndarray]:
    """The take with exact sensor orientations (the motion's bone frames seen through a random
    calibration) and the measured-only truth: the pose with the sensorless joints at rest, the
    spine bent evenly and the neck and head half each (what the orientations say)."""
    motion = load_take_motion(TakeSpec.from_dict(take.info.attrs["spec"]))
    body = performer_body(take)
    glob = motion.global_transforms()[1][:, body.rig_indices]          # (T, 21, 4) TC21 joint frames
    bones = glob[:, SENSOR_JOINTS]
    rng = np.random.default_rng(0)
    calib = ImuCalibration(rotations.canonical(rng.normal(size=(13, 4))), rotations.canonical(rng.normal(size=(13, 4))))
    calib = ImuCalibration(calib.ref / np.linalg.norm(calib.ref, axis=-1, keepdims=True),
                           calib.bone / np.linalg.norm(calib.bone, axis=-1, keepdims=True))
    # Eq. 10 inverted: q = R_iw^-1 R_bone R_ib
    q = rotations.multiply(rotations.multiply(rotations.conjugate(calib.ref), bones), calib.bone)
    exact = dataclasses.replace(take, info=dataclasses.replace(take.info, imu_calibration=calib),
                                imu_orientation=q, imu_valid=np.ones_like(take.imu_valid))
    local = np.zeros_like(glob)
    local[..., 0] = 1.0
    for j in SENSOR_JOINTS:  # relative to the nearest ancestor carrying a sensor
        a = TC21_PARENTS[j]
        while a > 0 and a not in SENSOR_JOINTS:
            a = TC21_PARENTS[a]
        local[:, j] = glob[:, j] if a < 0 else rotations.multiply(rotations.conjugate(glob[:, a]), glob[:, j])
    measured = solved_pose(body, spread_chains(local, SOLVED_CHAINS)).joints
    return exact, measured - measured[:, :1]


def test_exact_readings_of_a_synthetic_take_recover_the_pose(takes):
    take = read_take(takes["ideal"])
    exact, measured_only = _exact_take(take)
    truth = np.asarray(take.joints) - np.asarray(take.joints)[:, :1]
    # (the accelerations stay the simulator's, in its sensor frames: E_A off for the full solve)
    for config in (TakeSolveConfig(method="orientation"), TakeSolveConfig(acceleration=0.0)):
        joints = solve_take(exact, config)
        assert joints.shape == (take.num_frames, 21, 3) and np.abs(joints[:, 0]).max() == 0.0
        assert np.linalg.norm(joints - measured_only, axis=-1).max() * 1000 < 1.0
        assert np.linalg.norm(joints[:, LEGS] - truth[:, LEGS], axis=-1).max() * 1000 < 1.0
    # the simulator's ideal sensors through the AHRS and the T-pose calibration stay close
    assert _mpjpe_mm(solve_take(take, TakeSolveConfig(method="orientation")), take) < 15.0


def test_noisy_xsens_take_gives_a_plausible_error_and_a_fitted_prior_runs(takes, tmp_path):
    take = read_take(takes["xsens"])
    orientation = _mpjpe_mm(solve_take(take, TakeSolveConfig(method="orientation")), take)
    full = _mpjpe_mm(solve_take(take), take)
    assert 5.0 < orientation < 80.0 and 5.0 < full < 80.0
    prior = fit_take_prior([takes["ideal"], read_take(takes["ideal"])])
    assert len(prior.sources) == 2 and prior.num_components >= 1
    save_prior(prior, tmp_path / "prior.npz")
    with_prior = solve_take(take, TakeSolveConfig(prior=str(tmp_path / "prior.npz")))
    assert np.all(np.isfinite(with_prior)) and _mpjpe_mm(with_prior, take) < 80.0
    assert load_prior(tmp_path / "prior.npz").num_components == prior.num_components


ARM, FOREARM, HAND = (TC21.index(n) for n in ("LeftArm", "LeftForeArm", "LeftHand"))
LEG, FOOT = TC21.index("LeftLeg"), TC21.index("LeftFoot")


def _dropped(take: Take) -> Take:
    valid = np.asarray(take.imu_valid).copy()
    valid[:8, IMU_NAMES.index("L_LowArm")] = False    # missing from the start
    valid[40:55, IMU_NAMES.index("L_LowLeg")] = False  # drops out for a quarter second
    orientation = np.where(valid[..., None], take.imu_orientation, np.nan)
    acceleration = np.where(valid[..., None], take.imu_acceleration, np.nan)
    return dataclasses.replace(take, imu_valid=valid, imu_orientation=orientation, imu_acceleration=acceleration)


def _first_frames(take: Take, n: int) -> Take:
    return dataclasses.replace(take, **{k: getattr(take, k)[:n] for k in (
        "mattes", "joints", "imu_orientation", "imu_acceleration", "imu_gyro", "imu_magnetometer", "imu_valid")})


def test_streaming_frame_by_frame_equals_the_batch_solve(takes):
    take = _first_frames(_dropped(read_take(takes["xsens"])), 44)
    for config in (TakeSolveConfig(window=16), TakeSolveConfig(method="orientation")):
        batch = solve_take(take, config)
        stream = TakeSolveStream(take.info, performer_skeleton(take), config)
        frames = np.stack([stream.push_sample(take.sample(t)) for t in range(take.num_frames)])
        np.testing.assert_allclose(frames, batch, atol=1e-9)
        assert np.all(np.isfinite(batch))


def test_dropouts_and_nan_are_masked(takes):
    take = read_take(takes["xsens"])
    lossy_take = _dropped(take)
    config = TakeSolveConfig(method="orientation")
    clean, lossy = solve_take(take, config), solve_take(lossy_take, config)
    assert np.all(np.isfinite(lossy))
    # before the forearm sensor first reports, the elbow stays at rest: straight, as in the T-pose
    upper, lower = lossy[:8, FOREARM] - lossy[:8, ARM], lossy[:8, HAND] - lossy[:8, FOREARM]
    cos = (upper * lower).sum(-1) / np.linalg.norm(upper, axis=-1) / np.linalg.norm(lower, axis=-1)
    assert cos.min() > np.cos(np.radians(1.0))
    others = [j for j in range(21) if j not in (HAND, FOOT)]
    np.testing.assert_allclose(lossy[:, others], clean[:, others], atol=1e-12)
    np.testing.assert_allclose(lossy[8:40], clean[8:40], atol=1e-12)
    # during the shin dropout the foot follows the last shin orientation held (frame 39's)
    held = solve_take(_first_frames(lossy_take, 40), config)[-1]
    shin = lossy[40:55, FOOT] - lossy[40:55, LEG]
    assert np.all(np.isfinite(shin)) and np.linalg.norm(lossy[40:55, FOOT] - clean[40:55, FOOT], axis=-1).max() < 0.2
    knee_to_foot_39 = held[FOOT] - held[LEG]
    assert np.allclose(np.linalg.norm(shin, axis=-1), np.linalg.norm(knee_to_foot_39))
    full_clean, full_lossy = solve_take(take), solve_take(lossy_take)
    assert np.all(np.isfinite(full_lossy))
    assert abs(_mpjpe_mm(full_lossy, take) - _mpjpe_mm(full_clean, take)) < 10.0


def _as_real(take: Take) -> Take:
    """The take as a TotalCapture import stores it: no spec, the TC21 joint frames stored."""
    motion = load_take_motion(TakeSpec.from_dict(take.info.attrs["spec"]))
    glob = motion.global_transforms()[1][:, performer_body(take).rig_indices]
    return dataclasses.replace(take, info=dataclasses.replace(take.info, source="totalcapture", attrs={}, performer=None),
                               joint_orientations=glob)


def test_performer_skeleton_of_a_real_take_comes_from_its_joints_and_frames(takes):
    take = read_take(takes["ideal"])
    real = _as_real(take)
    synthetic, from_truth = performer_body(take).offsets, performer_body(real).offsets
    np.testing.assert_allclose(from_truth[1:], synthetic[1:], atol=1e-6)  # lengths and directions
    orientation = TakeSolveConfig(method="orientation")
    np.testing.assert_allclose(solve_take(real, orientation), solve_take(take, orientation), atol=1e-6)
    # the full solve differs by the sensor sites of head, hands and feet (no end sites in the Vicon skeleton)
    assert np.linalg.norm(solve_take(real) - solve_take(take), axis=-1).max() < 0.005
    with pytest.raises(InputFormatError, match="stores no joint orientations"):
        solve_take(dataclasses.replace(real, joint_orientations=None))


def test_bad_input_is_refused_with_the_take_named(takes):
    take = read_take(takes["ideal"])
    bare = dataclasses.replace(take, info=dataclasses.replace(take.info, imu_calibration=None))
    with pytest.raises(InputFormatError, match="'ideal' has no IMU calibration"):
        solve_take(bare)
    with pytest.raises(ConfigError, match="method"):
        TakeSolveConfig(method="magic")
    with pytest.raises(InputFormatError, match="prior"):
        solve_take(take, TakeSolveConfig(prior=str(takes["ideal"])))
    wrong = dataclasses.replace(take, info=dataclasses.replace(take.info, imu_names=tuple(reversed(IMU_NAMES))))
    with pytest.raises(InputFormatError, match="13 sensors"):
        solve_take(wrong)


def test_prior_of_a_real_take_comes_from_its_joint_orientations(takes):
    take = read_take(takes["ideal"])
    real = _as_real(take)
    from_spec, from_joints = fit_take_prior([take]), fit_take_prior([real])
    np.testing.assert_allclose(from_joints.mean, from_spec.mean, atol=1e-9)
    assert from_joints.num_components == from_spec.num_components
    with pytest.raises(InputFormatError, match="joint orientations"):
        fit_take_prior([dataclasses.replace(real, joint_orientations=None)])
