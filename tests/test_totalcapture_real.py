"""The IMU path on a take in the real TotalCapture files' conventions (tests/totalcapture_real.py,
written from the facts measured on a real take, not by our exporter): the fixture itself, the
IMU-only import, both calibration paths (the files, read as two public readers read them, and
the estimate on the first 10 s), the solve with and without a pose prior fitted on the Bandai
clips (another rig, its frames nothing like Vicon's), and the calibration T-pose on the Vicon
skeleton."""

from __future__ import annotations

import glob
from pathlib import Path

import numpy as np
import pytest

from totalcapture_real import C, FOREARMS, VICON_OFFSETS, write_real_take
from synthcap import rotations
from synthcap.cli import main
from synthcap.data.hdf5_take import read_take
from synthcap.data.sample import select_joints
from synthcap.datasets.totalcapture import TotalCaptureOptions, discover, import_totalcapture, read_sequence
from synthcap.errors import ConfigError, SensorFormatError
from synthcap.imu import formats
from synthcap.imu.calibration import bone_orientations, calibrate_from_motion, calibration_residuals
from synthcap.motion.joint_sets import IMU_NAMES, IMU_SEGMENTS, TC21
from synthcap.motion.sources import load_motion
from synthcap.motion.totalcapture_gt import Q_CANONICAL_TO_VICON, fk_residual, load_totalcapture_gt, read_totalcapture_gt
from synthcap.motion.tpose import prepend_tpose
from synthcap.solve import fit_prior, save_prior
from synthcap.solve.take_solve import TakeSolveConfig, performer, solve_take

pytestmark = pytest.mark.usefixtures("one_torch_thread")

BANDAI = sorted(glob.glob(str(Path(__file__).resolve().parents[1].parent / "shared" / "mocap" / "bandai1" / "*.bvh")))
SEGMENTS = [TC21.index(IMU_SEGMENTS[n]) for n in IMU_NAMES]
SECONDS = 16.0


@pytest.fixture(scope="module")
def real(tmp_path_factory):
    root = tmp_path_factory.mktemp("tc_real")
    return root, write_real_take(root / "TotalCapture", seconds=SECONDS, seed=0)


@pytest.fixture(scope="module")
def imported(real, tmp_path_factory):
    root, _ = real
    cache = tmp_path_factory.mktemp("tc_cache")
    return {cal: read_take(import_totalcapture(root / "TotalCapture", cache / cal, options=TotalCaptureOptions(
        imu_calibration=cal), progress=False)[0]) for cal in ("files", "estimate")}


@pytest.fixture(scope="module")
def bandai_prior(tmp_path_factory):
    """A PCA prior fitted on every 4th Bandai-Namco clip: another rig, whose frames fold every bone onto x."""
    path = tmp_path_factory.mktemp("prior") / "bandai.npz"
    save_prior(fit_prior([load_motion(c) for c in BANDAI[::4]]), path)
    return path


def _mpjpe_mm(joints: np.ndarray, take) -> float:
    truth = select_joints(np.asarray(take.joints), "tc17", root_relative=True)
    return float(np.mean(np.linalg.norm(select_joints(joints, "tc17") - truth, axis=-1)) * 1000.0)


# ---------------------------------------------------------------------- the fixture holds the facts
def test_the_fixture_holds_the_measured_facts(real):
    _, take = real
    motion = load_totalcapture_gt(take.paths["pos"], take.paths["ori"])
    positions, _ = read_totalcapture_gt(take.paths["pos"], take.paths["ori"])
    assert fk_residual(motion, positions).max() < 2e-4  # an exact FK skeleton in the Vicon frames (6 digits)
    for name, offset in VICON_OFFSETS.items():  # the measured offsets, carried into the Z-up world (C o)
        if name != "Hips":
            np.testing.assert_allclose(motion.skeleton.offsets[TC21.index(name)], C @ offset, atol=2e-5)
    # the Hips frame of the first frame: about 90 deg about x of the Vicon world
    axis_angle = rotations.to_axis_angle(rotations.from_matrix(take.frames[0, 0]))
    assert abs(np.degrees(axis_angle[0]) - 90.0) < 15.0
    # the soft tissue of the measured size: per-sensor medians 3-12 deg, 6 overall, p95 about 22, forearms 54-62
    angle = np.degrees(rotations.angle_between(rotations.from_matrix(take.tissue), np.array([1.0, 0, 0, 0])))
    medians = np.median(angle, axis=0)
    assert 2.9 <= medians.min() and medians.max() <= 12.0
    assert 5.0 < np.median(angle) < 7.0 and 18.0 < np.percentile(angle, 95) < 26.0
    for name in FOREARMS:
        assert 50.0 < np.percentile(angle[:, IMU_NAMES.index(name)], 95) < 62.0
    # the rest frames of the Vicon skeleton: the canonical T-pose is the Vicon frames' x right, y back, z down
    frames = performer(_gt_take(motion, positions)).rest.frames
    assert np.degrees(rotations.angle_between(frames, Q_CANONICAL_TO_VICON)).max() < 1e-6


def _gt_take(motion, positions):
    """The minimum of a take :func:`performer` reads: joints, joint frames, info."""
    from types import SimpleNamespace

    info = SimpleNamespace(source="totalcapture", attrs={}, name="gt", fps=60.0)
    return SimpleNamespace(info=info, joints=positions, joint_orientations=motion.global_transforms()[1])


# ---------------------------------------------------------------------- import
def test_imu_only_sequence_imports_without_cameras_or_video(real, imported, capsys):
    root, fixture = real
    index = discover(root / "TotalCapture")
    assert index.sequences == [("S1", "acting1")] and index.missing == []
    assert index.sources[("S1", "acting1")].imu_only and index.sources[("S1", "acting1")].calibration is None
    assert main(["import-totalcapture", str(root / "TotalCapture"), "--list"]) == 0  # no --out needed
    out = capsys.readouterr().out
    assert "sequence    S1 acting1   IMU and Vicon only" in out and "missing" not in out
    assert main(["import-totalcapture", str(root / "TotalCapture")]) == 2
    assert "--out CACHE is needed" in capsys.readouterr().err
    for take in imported.values():
        assert take.info.num_views == 0 and take.info.cameras == () and take.mattes.shape == (len(fixture.positions), 0, 0, 0)
        assert "no video" in take.info.attrs["vision"] and take.info.attrs["pvh_channels"] == []
        assert take.num_frames == len(fixture.positions)  # the IMU's 3 extra frames are cut
        np.testing.assert_allclose(take.joints, np.einsum("ij,tkj->tki", C, fixture.positions), atol=1e-4)
        assert take.joint_orientations.shape == (take.num_frames, 21, 4)
        assert take.info.attrs["imu_aux_fields"] and np.isfinite(take.imu_gyro).all()


def test_implausible_readings_are_refused_with_file_and_line(real, tmp_path):
    _, fixture = real
    text = fixture.paths["sensors"].read_text().split("\n")
    line = next(i for i, t in enumerate(text) if t.startswith("L_Foot\t") and i > 100)
    fields = text[line].split("\t")
    fields[5] = "2500.0"  # 250 g
    text[line] = "\t".join(fields)
    bad = tmp_path / "TotalCapture" / "S1"
    for kind in ("vicon", "imu"):
        (bad / kind).mkdir(parents=True)
    for key in ("pos", "ori"):
        (bad / "vicon" / fixture.paths[key].name).write_bytes(fixture.paths[key].read_bytes())
    (bad / "vicon" / "acting1").mkdir()
    for key in ("pos", "ori"):
        (bad / "vicon" / fixture.paths[key].name).rename(bad / "vicon" / "acting1" / fixture.paths[key].name)
    (bad / "imu" / fixture.paths["sensors"].name).write_text("\n".join(text))
    with pytest.raises(SensorFormatError, match=rf"Xsens.sensors:{line + 1}: sensor L_Foot frame \d+: \|acceleration\|"):
        read_sequence(tmp_path / "TotalCapture", "S1", "acting1", TotalCaptureOptions(imu_calibration="estimate", pvh=False))


# ---------------------------------------------------------------------- calibration
def _file_quaternions(path: Path) -> dict[str, np.ndarray]:
    """A calib_imu file's numbers as written: name -> (qx, qy, qz, qw)."""
    rows = [line.split() for line in path.read_text().splitlines()[1:] if line.strip()]
    return {r[0]: np.array([float(v) for v in r[1:]]) for r in rows}


def _matrix_wxyz(q: np.ndarray) -> np.ndarray:
    """The textbook rotation matrix of a quaternion w x y z, normalised first (PNP's articulate,
    MATLAB's quat2rotm): the files' 6 digits leave it a few 1e-6 off unit norm."""
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])  # fmt: skip


def _hamilton(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """MATLAB's quatmultiply (scalar first)."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return np.array([a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3, a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
                     a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1, a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0])  # fmt: skip


def test_calibration_files_are_read_as_two_public_readers_read_them(real):
    """Xinyu-Yi/PNP process.py and gait-tech/gaittoolbox runTCD01Experiment.m + loadCalib.m,
    reimplemented from their code on the same numbers: the Vicon bone orientation of each
    sensor reading (Vicon world, Y up) equals ours, and the fixture's truth up to soft tissue."""
    _, fixture = real
    ref_file, bone_file = _file_quaternions(fixture.paths["ref"]), _file_quaternions(fixture.paths["bone"])
    sensors = formats.read_sensors(fixture.paths["sensors"])
    ours = bone_orientations(sensors.orientation, formats.read_calibration(fixture.paths["ref"], fixture.paths["bone"]))
    ours_yup = rotations.to_matrix(rotations.change_frame(ours, rotations.conjugate(rotations.Q_Y_UP_TO_Z_UP)))
    frames = range(0, len(sensors.orientation), 97)
    for s, name in enumerate(IMU_NAMES):
        qx, qy, qz, qw = bone_file[name]
        rsb = _matrix_wxyz(np.array([qw, qx, qy, qz])).T          # PNP: q = line[4], line[1:4]; RSB = R^T
        rx, ry, rz, rw = ref_file[name]
        rim = _matrix_wxyz(np.array([rw, rx, ry, rz])).T          # RIM = R^T
        ib = np.array([qw, qx, qy, qz])                           # gaittoolbox loadCalib: [rval(4) rval(1:3)]
        ir = np.array([rw, rx, ry, rz])
        for t in frames:
            q_sensor = sensors.orientation[t, s]                  # .sensors: w x y z
            pnp = rim.T @ _matrix_wxyz(q_sensor) @ rsb            # RIM^T R_IS RSB
            gait = _hamilton(ir, _hamilton(q_sensor, ib * np.array([1, -1, -1, -1])))  # quatconj(calibIB)
            np.testing.assert_allclose(ours_yup[t, s], pnp, atol=1e-6)
            np.testing.assert_allclose(ours_yup[t, s], _matrix_wxyz(gait), atol=1e-6)
    truth = rotations.from_matrix(fixture.frames[:, SEGMENTS])
    residual = np.degrees(rotations.angle_between(rotations.from_matrix(ours_yup[: len(truth)]), truth))
    # the true calibration: what is left is the soft tissue, exactly (A N_t against A_t)
    tissue = np.degrees(rotations.angle_between(rotations.from_matrix(fixture.tissue[: len(truth)]), np.array([1.0, 0, 0, 0])))
    np.testing.assert_allclose(residual, tissue, atol=0.01)


def test_estimate_on_the_first_10_s_recovers_one_shared_reference(real, imported):
    _, fixture = real
    est, files = imported["estimate"].info.imu_calibration, imported["files"].info.imu_calibration
    assert np.ptp(est.ref, axis=0).max() == 0.0  # one R_iw for the 13 sensors
    # 10 s of soft tissue (slow: few independent samples) leave the fit a degree or two off the truth
    assert np.degrees(rotations.angle_between(est.ref, files.ref)).max() < 3.0
    error = np.degrees(rotations.angle_between(est.bone, files.bone))
    assert np.median(error) < 4.0 and error.max() < 10.0, error.round(1)
    # it is the least-squares fit: on the window its chordal cost is below the truth's, at the soft-tissue floor
    take = imported["estimate"]
    bones, readings = take.joint_orientations[:600][:, SEGMENTS], take.imu_orientation[:600]
    cost = {name: np.mean(1.0 - np.cos(np.radians(calibration_residuals(readings, bones, c))))
            for name, c in (("estimate", est), ("truth", files))}
    assert cost["estimate"] < cost["truth"]
    assert np.median(calibration_residuals(readings, bones, est)) < 7.0


def test_estimate_refuses_a_window_that_turns_about_one_axis_and_names_one_that_does_not(tmp_path):
    write_real_take(tmp_path / "TotalCapture", seconds=6.0, seed=3, calib_files=False, turn_frames=120)
    options = TotalCaptureOptions(imu_calibration="estimate", calibration_frames=120, pvh=False)
    with pytest.raises(ConfigError, match=r"s1_acting1: imu_calibration='estimate' from frames 0-120 \(2.0 s\): .*turn "
                                          r"about one axis only.*frames 0-240 do: --calibration-start 0 --calibration-frames 240"):
        read_sequence(tmp_path / "TotalCapture", "S1", "acting1", options)
    take = read_sequence(tmp_path / "TotalCapture", "S1", "acting1", TotalCaptureOptions(
        imu_calibration="estimate", calibration_start=120, calibration_frames=300, pvh=False))
    assert np.isfinite(take.info.imu_calibration.bone).all()


def test_a_still_sensor_is_calibrated_by_the_shared_reference():
    rng = np.random.default_rng(5)
    ref = rotations.normalize(rng.normal(size=4))
    offsets = rotations.normalize(rng.normal(size=(3, 4)))
    bones = rotations.from_axis_angle(np.cumsum(rng.normal(scale=0.05, size=(200, 3, 3)), axis=0))
    bones[:, 2] = bones[0, 2]  # the third bone never moves
    readings = rotations.multiply(rotations.multiply(rotations.conjugate(ref), bones), offsets)
    calib = calibrate_from_motion(readings, bones, names=("a", "b", "c"))
    assert np.degrees(rotations.angle_between(calib.ref, ref)).max() < 1e-6
    assert np.degrees(rotations.angle_between(calib.bone, offsets)).max() < 1e-6
    readings[:, 1] = np.nan
    with pytest.raises(ConfigError, match="sensor b has no frame with both its reading and its bone orientation finite"):
        calibrate_from_motion(readings, bones, names=("a", "b", "c"))


# ---------------------------------------------------------------------- solve
@pytest.fixture(scope="module")
def procedural_prior(tmp_path_factory):
    """A PCA prior fitted on procedural motions of other seeds, on the procedural rig (frames x left, y back, z up)."""
    from synthcap.motion.procedural import default_motion

    path = tmp_path_factory.mktemp("prior") / "procedural.npz"
    motions = [default_motion("random", SECONDS, s) for s in (11, 12, 13)] + [default_motion("walk", 10.0, 11)]
    save_prior(fit_prior(motions), path)
    return path


def test_solve_on_the_real_conventions(imported, procedural_prior, bandai_prior):
    """MPJPE tc17 of the IMU solve on the real-convention take for both calibration paths and
    solve methods (printed for the record). The floor is the soft tissue of the measured size
    (the real take: 47-49 mm before the conventions were fixed, 42.4 for an independent
    orientation-only FK). A prior transferred from the procedural rig (its motion family,
    other seeds) improves the full solve; the Bandai-fitted prior does not on this take (its
    clavicles and arm poses are another family's: see the Bandai test below)."""
    results = {}
    for cal, take in imported.items():
        for method, config in (("orientation", TakeSolveConfig(method="orientation")), ("full", TakeSolveConfig()),
                               ("full + procedural prior", TakeSolveConfig(prior=str(procedural_prior))),
                               ("full + Bandai prior", TakeSolveConfig(prior=str(bandai_prior)))):
            results[cal, method] = _mpjpe_mm(solve_take(take, config), take)
    print({f"{c} {m}": round(v, 1) for (c, m), v in results.items()})
    for cal in ("files", "estimate"):
        assert results[cal, "orientation"] < 45.0 and results[cal, "full"] < 45.0
        assert results[cal, "full + procedural prior"] < results[cal, "full"] - 0.5
        assert results[cal, "full + Bandai prior"] < 50.0
    assert results["estimate", "full + procedural prior"] < 42.0


def test_a_bandai_prior_improves_the_solve_on_tc_style_frames(bandai_prior):
    """Bandai clips the prior was not fitted on, moved onto a skeleton in TotalCapture's Vicon
    frames (x right, y back, z down in the T-pose: canonical frame x Q_CANONICAL_TO_VICON),
    read through Eq. 10 with one shared R_iw, per-sensor offsets and the soft tissue of the
    measured size: the prior fitted on the Bandai rig improves the solve (on average, and no
    clip by more than a millimetre the worse)."""
    from totalcapture_real import soft_tissue

    from synthcap.data.sample import Take, TakeInfo
    from synthcap.imu.readings import ImuCalibration
    from synthcap.motion.rest_frames import rest_frames
    from synthcap.solve.kinematics_torch import Tc21Body

    rng = np.random.default_rng(0)
    gains = []
    for clip in [c for c in BANDAI if c not in BANDAI[::4]][::20]:
        motion = load_motion(clip)
        canonical = rest_frames(motion.skeleton, motion).canonical_motion(motion)
        body = Tc21Body.from_skeleton(canonical.skeleton)
        positions, frames = (a[:, body.rig_indices] for a in canonical.global_transforms())
        vicon = rotations.multiply(frames, Q_CANONICAL_TO_VICON)
        ref, bone = rotations.normalize(rng.normal(size=4)), rotations.normalize(rng.normal(size=(13, 4)))
        tissue = rotations.from_matrix(soft_tissue(rng, len(vicon)))
        readings = rotations.multiply(rotations.multiply(rotations.conjugate(ref), rotations.multiply(vicon[:, SEGMENTS], tissue)), bone)
        t = len(vicon)
        info = TakeInfo(Path(clip).stem, "totalcapture", 60.0, (), imu_calibration=ImuCalibration(np.tile(ref, (13, 1)), bone))
        zeros = np.zeros((t, 13, 3))
        take = Take(info, None, positions, readings, zeros, zeros, zeros, np.ones((t, 13), bool), joint_orientations=vicon)
        assert np.degrees(rotations.angle_between(performer(take).rest.frames, Q_CANONICAL_TO_VICON)).max() < 1e-6
        without = _mpjpe_mm(solve_take(take, TakeSolveConfig(acceleration=0.0)), take)
        with_prior = _mpjpe_mm(solve_take(take, TakeSolveConfig(acceleration=0.0, prior=str(bandai_prior))), take)
        gains.append(without - with_prior)
    print("Bandai prior on TC-style frames, mm gained per clip:", np.round(gains, 1))
    assert np.mean(gains) > 0.5 and min(gains) > -1.0


def test_calibration_tpose_of_the_vicon_skeleton_is_upright(real):
    _, fixture = real
    motion = load_totalcapture_gt(fixture.paths["pos"], fixture.paths["ori"])
    rest_pose = motion.skeleton.rest_positions()
    assert np.ptp(rest_pose[:, 2]) < 0.3  # the Vicon skeleton's identity pose lies flat
    joints = prepend_tpose(motion, 1.0, 0.5).joint_positions()[0]
    at = {n: joints[TC21.index(n)] for n in TC21}
    assert at["Head"][2] - at["Hips"][2] > 0.6
    for side in ("Left", "Right"):
        arm = at[f"{side}Hand"] - at[f"{side}Arm"]
        leg = at[f"{side}Foot"] - at[f"{side}UpLeg"]
        assert abs(arm[2]) < 0.02 * np.linalg.norm(arm) and leg[2] < -0.99 * np.linalg.norm(leg)


def test_a_prior_fitted_on_real_convention_takes_holds_on_another_rig(real, imported, tmp_path):
    """And back: fitted on takes in the Vicon frames, the prior is the one the same motion gives
    on the procedural rig (pose vectors relative to each rig's T-pose), and it improves the
    solve of a synthetic take of that rig."""
    from synthcap.data.hdf5_take import write_take
    from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer
    from synthcap.motion.procedural import default_motion
    from synthcap.solve.take_solve import fit_take_prior

    from_vicon = fit_take_prior([imported["files"]])
    from_rig = fit_prior([default_motion("random", SECONDS, 0)])
    assert from_vicon.num_components == from_rig.num_components
    np.testing.assert_allclose(from_vicon.mean, from_rig.mean, atol=1e-6)
    np.testing.assert_allclose(np.abs((from_vicon.components * from_rig.components).sum(1)), 1.0, atol=1e-6)
    save_prior(from_vicon, tmp_path / "vicon.npz")
    spec = TakeSpec("r", "procedural:random?seconds=4&seed=5", 4, imu_preset="xsens", frames=(60, 240), rig="human36m",
                    width=40, height_px=32, detector="none", occlusion="labels")
    with TakeSynthesizer(spec) as synth:
        take = read_take(write_take(tmp_path / "r.h5", synth))
    without, with_prior = _mpjpe_mm(solve_take(take), take), _mpjpe_mm(solve_take(take, TakeSolveConfig(prior=str(tmp_path / "vicon.npz"))), take)
    assert with_prior < without - 2.0, (without, with_prior)
