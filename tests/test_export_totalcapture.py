"""TotalCapture-format export: every file read back with the existing readers and compared with the take."""

from __future__ import annotations

import argparse
import json

import cv2
import numpy as np
import pytest

from synthcap import rotations
from synthcap.imu.calibration import bone_orientations
from synthcap.motion.joint_sets import IMU_NAMES, IMU_SEGMENTS, TC21
from synthcap.cameras import read_calibration
from synthcap.datasets.totalcapture.export import (
    MANIFEST,
    export_totalcapture,
    sequence_names,
)
from synthcap.cli.export_totalcapture import add_export_parser
from synthcap.data.hdf5_take import read_take, write_take
from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer
from synthcap.errors import ConfigError, InputFormatError
from synthcap.imu import formats
from synthcap.motion.totalcapture_gt import (
    INCH_M, Q_CANONICAL_TO_VICON, fk_residual, load_totalcapture_gt, read_totalcapture_gt,
)

FRAMES = 6
SIZE = (64, 48)


def _write(root, name, motion, seed, **options):
    spec = TakeSpec(name=name, motion=motion, seed=seed, width=SIZE[0], height_px=SIZE[1], frames=(0, FRAMES),
                    imu_preset="harsh", detector="none", **options)  # fmt: skip
    with TakeSynthesizer(spec) as synth:
        return write_take(root / f"{name}.h5", synth)


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    root = tmp_path_factory.mktemp("generated")
    _write(root, "t0_walk", "procedural:walk?seconds=3&seed=1", 0, store_rgb=True)
    _write(root, "t1_walk", "procedural:walk?seconds=3&seed=4", 5, store_rgb=True)
    return root


@pytest.fixture(scope="module")
def exported(generated, tmp_path_factory):
    out = tmp_path_factory.mktemp("totalcapture")
    return out, export_totalcapture(generated, out, subject="S3")


def _frames(path):
    cap = cv2.VideoCapture(str(path))
    assert cap.isOpened(), path
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    cap.release()
    return np.stack(frames)


def test_distributed_layout_and_manifest(exported):
    out, seqs = exported
    assert [(s.take, s.subject, s.sequence, s.frames) for s in seqs] == [
        ("t0_walk", "S3", "walking1", FRAMES), ("t1_walk", "S3", "walking2", FRAMES)]  # fmt: skip
    f = seqs[1].files
    assert f.videos[7] == out / "S3" / "video" / "walking2" / "TC_S3_walking2_cam8.mp4"
    assert f.mattes[0] == out / "S3" / "mattes" / "walking2" / "TC_S3_walking2_cam1.mp4"
    assert f.gt_pos == out / "S3" / "vicon" / "walking2" / "gt_skel_gbl_pos.txt"
    assert f.sensors == out / "S3" / "imu" / "s3_walking2_Xsens.sensors"
    assert f.imu_ref == out / "S3" / "imu" / "s3_walking2_calib_imu_ref.txt"
    assert f.aux == out / "S3" / "gyro_mag" / "walking2_Xsens_AuxFields.sensors"
    assert f.calibration == (out / "calibration.cal",)
    assert all(p.is_file() for s in seqs for p in s.files.all())
    assert formats.find_sensor_file(out / "S3" / "gyro_mag", "S3", "walking2", aux=True) == f.aux
    assert '"sequence": "walking2"' in (out / MANIFEST).read_text()


def test_calibration_reads_back_exactly(generated, exported):
    out, _ = exported
    take = read_take(generated / "t0_walk.h5")
    cameras = read_calibration(out / "calibration.cal")
    assert len(cameras) == take.info.num_views
    for got, want in zip(cameras, take.info.cameras):
        assert (got.width, got.height) == SIZE
        # the file is in TotalCapture's Y-up world: R_file = R C (a signed column permutation, exact)
        np.testing.assert_array_equal(got.R, want.R @ rotations.Y_UP_TO_Z_UP)
        np.testing.assert_array_equal(got.t, want.t)
        assert (got.fx, got.fy, got.cx, got.cy, got.k1) == (want.fx, want.fy, want.cx, want.cy, want.k1)


def test_vicon_ground_truth_reads_back(generated, exported):
    _, seqs = exported
    take = read_take(generated / "t1_walk.h5")
    f = seqs[1].files
    positions, orientations = read_totalcapture_gt(f.gt_pos, f.gt_ori)
    # %g keeps 6 significant digits of inches: half a unit in the 6th digit of the largest value.
    tolerance = 0.5e-5 * np.abs(take.joints / INCH_M).max() * INCH_M
    np.testing.assert_allclose(positions, take.joints, rtol=0, atol=tolerance)
    assert np.abs(positions - take.joints).max() > 0  # really went through the text
    np.testing.assert_allclose(np.linalg.norm(orientations, axis=-1), 1.0, atol=1e-5)
    motion = load_totalcapture_gt(f.gt_pos, f.gt_ori)  # checks positions follow orientations rigidly
    assert fk_residual(motion, positions).max() < 1e-4
    # The real files' Vicon frames (x right, y back, z down in the T-pose), whatever the rig's own:
    # in the file's Y-up world the Hips frame's z points down, and the bones run along -z (spine),
    # +z (legs) and +-x (arms) of their parents' frames. (The reader's C R C^-1 carries the file's
    # local z to synthcap's local -y.)
    down = rotations.rotate(orientations[:, 0], np.array([0.0, -1.0, 0.0]))
    assert (down[:, 2] < -0.8).all()
    in_file = motion.skeleton.offsets @ rotations.Y_UP_TO_Z_UP  # rows: C^T o
    spine, leg, arm = (in_file[TC21.index(n)] for n in ("Spine1", "RightLeg", "RightForeArm"))
    assert spine[2] < -0.9 * np.linalg.norm(spine) and leg[2] > 0.99 * np.linalg.norm(leg)
    assert arm[0] > 0.99 * np.linalg.norm(arm)


def test_imu_files_read_back(generated, exported):
    _, seqs = exported
    take = read_take(generated / "t0_walk.h5")
    f = seqs[0].files
    aux = formats.read_sensors(f.aux)
    basic = formats.read_sensors(f.sensors)
    assert basic.gyro is None and aux.orientation.shape == (FRAMES, 13, 4)
    for got, want in ((aux.orientation, take.imu_orientation), (aux.acceleration, take.imu_acceleration),
                      (aux.gyro, take.imu_gyro), (aux.magnetometer, take.imu_magnetometer),
                      (basic.orientation, take.imu_orientation), (basic.acceleration, take.imu_acceleration)):  # fmt: skip
        np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
        np.testing.assert_allclose(got, want, rtol=1e-8, atol=1e-7, equal_nan=True)  # %.9g of float32
    assert np.isnan(take.imu_orientation).any() and np.isfinite(take.imu_orientation).any()  # dropouts survive as nan
    calib = formats.read_calibration(f.imu_ref, f.imu_bone)
    np.testing.assert_allclose(calib.ref, take.info.imu_calibration.ref, atol=1e-8)
    # the offsets refer to the Vicon frames: R_ib' = Q^-1 G R_ib (the procedural rig's G is the identity)
    to_vicon = rotations.conjugate(Q_CANONICAL_TO_VICON)
    assert rotations.angle_between(calib.bone, rotations.multiply(to_vicon, take.info.imu_calibration.bone)).max() < 1e-7
    # so Eq. 10 with the files' calibration gives the exported Vicon bone frames (up to the simulated sensor error)
    _, vicon = read_totalcapture_gt(f.gt_pos, f.gt_ori)
    bones = bone_orientations(aux.orientation, calib)
    error = np.degrees(rotations.angle_between(bones, vicon[:, [TC21.index(IMU_SEGMENTS[n]) for n in IMU_NAMES]]))
    assert np.nanmedian(error) < 5.0


def test_videos_read_back(generated, exported):
    _, seqs = exported
    take = read_take(generated / "t0_walk.h5")
    f = seqs[0].files
    rgb_error, matte_error = [], []
    for v in range(take.info.num_views):
        rgb = _frames(f.videos[v])
        matte = _frames(f.mattes[v])
        assert rgb.shape == (FRAMES, SIZE[1], SIZE[0], 3) and matte.shape == rgb.shape
        rgb_error.append(np.abs(rgb[..., ::-1].astype(np.float64) - take.rgb[:, v]).mean())
        matte_error.append(np.abs(matte[..., 0] / 255.0 - take.mattes[:, v]).mean())
    assert np.mean(rgb_error) < 6.0  # grey levels of 255, mp4v at a tiny size
    assert np.mean(matte_error) < 0.01
    assert take.mattes.mean() > 0.01  # the performer is in view, so the matte check means something


def test_per_sequence_layout(generated, tmp_path):
    seqs = export_totalcapture(generated / "t1_walk.h5", tmp_path, subject="s2", layout="per_sequence")
    folder = tmp_path / "s2" / "walking1"
    names = {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()}
    assert {"calibration.cal", "TC_S2_walking1_cam1.mp4", "mattes/TC_S2_walking1_cam8.mp4", "gt_skel_gbl_pos.txt",
            "gt_skel_gbl_ori.txt", "s2_walking1_Xsens.sensors", "walking1_Xsens_AuxFields.sensors",
            "s2_walking1_calib_imu_ref.txt", "s2_walking1_calib_imu_bone.txt"} <= names  # fmt: skip
    assert (tmp_path / "calibration.cal").read_text() == (folder / "calibration.cal").read_text()
    assert seqs[0].files.gt_pos == folder / "gt_skel_gbl_pos.txt"
    assert _frames(seqs[0].files.videos[2]).shape[0] == FRAMES


def test_second_export_into_the_same_root(generated, exported):
    out, _ = exported
    with pytest.raises(InputFormatError, match="already exists"):
        export_totalcapture(generated / "t0_walk.h5", out, subject="S3")
    again = export_totalcapture(generated / "t0_walk.h5", out, subject="S3", overwrite=True)
    assert again[0].sequence == "walking1"
    other = export_totalcapture(generated / "t1_walk.h5", out, subject="S5")  # shares calibration.cal
    assert other[0].files.videos[0].is_file()
    manifest = json.loads((out / MANIFEST).read_text())["sequences"]
    assert sorted((e["subject"], e["sequence"], e["take"]) for e in manifest) == [
        ("S3", "walking1", "t0_walk"), ("S3", "walking2", "t1_walk"), ("S5", "walking1", "t1_walk")]  # fmt: skip


def test_sequence_names():
    assert sequence_names(["walk", "walk", "random", "rom", "acting", "Foo_Bar2", "walk", ""]) == [
        "walking1", "walking2", "freestyle1", "rom1", "acting1", "foobar1", "walking3", "synthetic1"]  # fmt: skip


def test_bad_input(generated, tmp_path):
    no_rgb = _write(tmp_path, "plain", "procedural:walk?seconds=3&seed=1", 0)
    with pytest.raises(InputFormatError, match="store_rgb") as err:
        export_totalcapture(no_rgb, tmp_path / "out")
    assert "'plain'" in str(err.value) and str(no_rgb) in str(err.value)
    assert not (tmp_path / "out").exists()  # checked before writing anything
    with pytest.raises(ConfigError, match="subject"):
        export_totalcapture(generated, tmp_path / "out", subject="P1")
    with pytest.raises(ConfigError, match="layout"):
        export_totalcapture(generated, tmp_path / "out", layout="flat")
    other_rig = _write(tmp_path, "other_rig", "procedural:walk?seconds=3&seed=1", 0, store_rgb=True, rig="human36m")
    with pytest.raises(InputFormatError, match="other cameras"):
        export_totalcapture([generated / "t0_walk.h5", other_rig], tmp_path / "out")


def test_cli(generated, tmp_path, capsys):
    parser = argparse.ArgumentParser(prog="synthcap")
    add_export_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["export-totalcapture", str(generated / "t0_walk.h5"), str(tmp_path), "--subject", "S4",
                              "--layout", "per_sequence"])  # fmt: skip
    assert args.func(args) == 0
    assert "t0_walk -> S4 walking1 (6 frames)" in capsys.readouterr().out
    assert (tmp_path / "s4" / "walking1" / "TC_S4_walking1_cam1.mp4").is_file()
