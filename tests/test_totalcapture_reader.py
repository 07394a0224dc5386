"""TotalCapture reader: hand-written fixtures of every file kind (with the dataset's quirks),
both layouts, missing and malformed files, and the round trip synthetic take -> TotalCapture
files (the exporter) -> reader / HDF5 cache -> the same sample."""

from __future__ import annotations

import argparse
import json
import shutil
import warnings

import cv2
import h5py
import numpy as np
import pytest

from synthcap import rotations
from synthcap.cameras import read_calibration
from synthcap.cameras.model import Camera, CameraArray, look_at_extrinsics
from synthcap.datasets.totalcapture.export import calibration_text, export_totalcapture
from synthcap.data.hdf5_take import IMU_FIELDS, read_pvh, read_take, write_take
from synthcap.data.sample import Take
from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer
from synthcap.datasets.totalcapture import (
    TotalCaptureOptions,
    discover,
    import_totalcapture,
    parse_sequence,
    read_sequence,
)
from synthcap.cli.import_totalcapture import add_import_parser
from synthcap.datasets.totalcapture.video import VideoStream, estimate_clean_plate, matte_image
from synthcap.errors import CalibrationFormatError, ConfigError, InputFormatError, MotionFormatError, SensorFormatError
from synthcap.imu.calibration import bone_orientations
from synthcap.imu.formats import SensorFile, write_calibration, write_sensors
from synthcap.imu.readings import ImuCalibration
from synthcap.motion.joint_sets import IMU_NAMES, IMU_SEGMENTS, TC17, TC21
from synthcap.motion.totalcapture_gt import Q_CANONICAL_TO_VICON, write_totalcapture_gt
from synthcap.solve.take_solve import TakeSolveConfig, performer, solve_take
from synthcap.vision.matting import SubtractionConfig, background_subtraction_matte
from synthcap.vision.semantic import GROUPS

FRAMES = 12
SIZE = (64, 48)
SEGMENTS = [TC21.index(IMU_SEGMENTS[n]) for n in IMU_NAMES]


# ---------------------------------------------------------------------- hand-written fixtures
def _quirky(text: str) -> bytes:
    """CRLF line ends, a blank line after the first and an extra blank line at the end."""
    lines = text.split("\n")
    return ("\r\n".join(lines[:1] + [""] + lines[1:]) + "\r\n\r\n").encode()


def _tiny_cameras() -> list[Camera]:
    cams = []
    for k, angle in enumerate((0.0, 2.1)):
        pos = [4.0 * np.cos(angle), 4.0 * np.sin(angle), 1.5]
        R, t = look_at_extrinsics(pos, [0.0, 0.0, 1.0])
        cams.append(Camera(f"cam{k + 1}", 40.0, 40.0, 15.5, 11.5, -0.01, R, t, 32, 24))
    return cams


def _write_video(path, frames_rgb, fps=60.0):
    path.parent.mkdir(parents=True, exist_ok=True)
    h, w = frames_rgb[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    for f in frames_rgb:
        writer.write(np.ascontiguousarray(f[..., ::-1]))
    writer.release()


class Handmade:
    """A two-camera sequence S2 walking2 written file by file with the quirks; ``truth`` holds
    what each file says. Vicon 5 frames, video 6, IMU 7 (the take is 5 frames long)."""

    def __init__(self, root, layout="distributed", vicon=5, video=6, imu=7, seed=0):
        rng = np.random.default_rng(seed)
        self.root = root
        self.cameras = _tiny_cameras()
        self.positions = rng.uniform(-1, 1, (vicon, 21, 3)).round(3)
        steps = rng.normal(scale=0.08, size=(vicon, 21, 3))
        self.orientations = rotations.from_axis_angle(np.cumsum(steps, axis=0))
        # One IMU world for all sensors (as the real Xsens take), an offset per sensor.
        self.calibration = ImuCalibration(np.repeat(rotations.normalize(rng.normal(size=(1, 4))), 13, axis=0),
                                          rotations.normalize(rng.normal(size=(13, 4))))
        # Sensor readings consistent with Eq. 10 for the Vicon frames: B = R_iw^-1 A R_ib.
        bones = self.orientations[:, SEGMENTS]
        measured = rotations.multiply(rotations.multiply(rotations.conjugate(self.calibration.ref), bones),
                                      self.calibration.bone)
        extra = rotations.normalize(rng.normal(size=(imu - vicon, 13, 4)))
        self.imu = {"orientation": np.concatenate([measured, extra]), "acceleration": rng.normal(size=(imu, 13, 3)),
                    "gyro": rng.normal(size=(imu, 13, 3)), "magnetometer": rng.normal(size=(imu, 13, 3))}
        self.mattes = [(rng.uniform(size=(video, 24, 32)) > 0.5).astype(np.uint8) * 255 for _ in self.cameras]
        self.mattes = [np.stack([cv2.resize(cv2.resize(m, (4, 3), interpolation=cv2.INTER_AREA), (32, 24),
                                            interpolation=cv2.INTER_NEAREST) for m in cam]) for cam in self.mattes]
        self.layout = layout
        self.write()

    def paths(self):
        r = self.root
        if self.layout == "distributed":
            s = r / "S2"
            return {"cal": r / "calibration.cal", "video": s / "video" / "walking2", "matte": s / "mattes" / "walking2",
                    "pos": s / "vicon" / "walking2" / "gt_skel_gbl_pos.txt", "ori": s / "vicon" / "walking2" / "gt_skel_gbl_ori.txt",
                    "sensors": s / "imu" / "s2_walking2_Xsens.sensors", "aux": s / "gyro_mag" / "Walking2_Xsens_AuxFields.sensors",
                    "ref": s / "imu" / "s2_walking2_calib_imu_ref.txt", "bone": s / "imu" / "s2_walking2_calib_imu_bone.txt"}  # fmt: skip
        f = r / "s2" / "walking2"
        return {"cal": f / "calibration.cal", "video": f, "matte": f / "mattes", "pos": f / "gt_skel_gbl_pos.txt",
                "ori": f / "gt_skel_gbl_ori.txt", "sensors": f / "s2_walking2_Xsens.sensors",
                "aux": f / "walking2_Xsens_AuxFields.sensors", "ref": f / "s2_walking2_calib_imu_ref.txt",
                "bone": f / "s2_walking2_calib_imu_bone.txt"}  # fmt: skip

    def write(self):
        p = self.paths()
        for path in p.values():
            (path if path.suffix == "" else path.parent).mkdir(parents=True, exist_ok=True)
        p["cal"].write_bytes(_quirky(calibration_text(self.cameras)))  # TotalCapture's Y-up world
        write_totalcapture_gt((self.positions, self.orientations), p["pos"], p["ori"])
        for key in ("pos", "ori"):
            p[key].write_bytes(_quirky(p[key].read_text()))  # trailing TABs are the format's own
        # Sensor order shuffled per file (looked up by name), trailing TABs, CRLF, blank lines.
        order = np.random.default_rng(1).permutation(13)
        names = tuple(IMU_NAMES[i] for i in order)
        arrays = {k: v[:, order] for k, v in self.imu.items()}
        write_sensors(p["sensors"], SensorFile(names, arrays["orientation"], arrays["acceleration"]))
        write_sensors(p["aux"], SensorFile(names, *(arrays[k] for k in ("orientation", "acceleration", "gyro", "magnetometer"))))
        for key in ("sensors", "aux"):
            text = "\n".join(line + "\t" if "\t" in line and not line[0].isdigit() else line
                             for line in p[key].read_text().split("\n"))  # fmt: skip
            p[key].write_bytes(_quirky(text))
        calib = ImuCalibration(self.calibration.ref[order], self.calibration.bone[order])
        write_calibration(p["ref"], p["bone"], calib, names)
        for key in ("ref", "bone"):
            p[key].write_bytes(_quirky(p[key].read_text()))
        for k, (cam, mattes) in enumerate(zip(self.cameras, self.mattes), start=1):
            _write_video(p["matte"] / f"TC_S2_walking2_cam{k}.mp4", [np.repeat(m[..., None], 3, -1) for m in mattes])
            _write_video(p["video"] / f"TC_S2_walking2_cam{k}.mp4", [np.full((24, 32, 3), 90, np.uint8)] * len(mattes))


@pytest.mark.parametrize("layout", ["distributed", "per_sequence"])
def test_handwritten_files_with_quirks(tmp_path, layout):
    made = Handmade(tmp_path, layout)
    made.imu["orientation"][2, 4] = 0.0  # a dropout written as a zero quaternion
    made.write()
    index = discover(tmp_path)
    assert index.layout == layout and index.sequences == [("S2", "walking2")] and index.missing == []
    take = read_sequence(tmp_path, "s2", "walking2", TotalCaptureOptions(pvh=False))
    a = take.alignment
    assert (a.lengths["vicon"], a.lengths["video"], a.lengths["imu"], take.num_frames) == (5, 6, 7, 5)
    assert take.info.attrs["alignment"]["lengths"]["matte cam2"] == 6  # lengths reported per file
    # Vicon: %g of inches; orientations as written.
    np.testing.assert_allclose(take.joints, made.positions, atol=2e-6)
    d = np.abs(np.sum(take.joint_orientations * made.orientations, axis=-1))
    assert d.min() > 1 - 1e-9
    # IMU: shuffled order in the files, back in IMU_NAMES order; AuxFields (capitalised name) used.
    imu = take.imu_arrays()
    valid = np.ones((5, 13), bool)
    valid[2, 4] = False
    np.testing.assert_array_equal(imu["valid"], valid)
    for key in ("orientation", "acceleration", "gyro", "magnetometer"):
        np.testing.assert_allclose(imu[key][valid], made.imu[key][:5][valid], rtol=1e-7, atol=1e-8)
        assert np.isnan(imu[key][2, 4]).all()
    assert take.info.attrs["imu_aux_fields"]
    # The files' calibration turns the readings into the Vicon bone frames (R = R(q_ref) R(q_sensor) R(q_bone)^T).
    bones = bone_orientations(imu["orientation"], take.info.imu_calibration)
    assert np.degrees(rotations.angle_between(bones, take.joint_orientations[:, SEGMENTS])[valid]).max() < 1e-3
    # Cameras bit-exact through CRLF and blank lines.
    for got, want in zip(take.info.cameras, made.cameras):
        np.testing.assert_array_equal(got.R, want.R)
        assert (got.fx, got.cx, got.k1, got.width, got.height) == (want.fx, want.cx, want.k1, 32, 24)
    # Cameras and joints share one world: the files' own numbers (inches x 0.0254, Y up, and the
    # calibration as written, x_cam = R x + t) project to the pixels the converted ones give.
    raw = read_calibration(made.paths()["cal"])
    lines = [ln for ln in made.paths()["pos"].read_text().splitlines()[1:] if ln.strip()]
    y_up = np.array([[float(v) for v in ln.split()] for ln in lines]).reshape(-1, 21, 3) * 0.0254
    np.testing.assert_allclose(CameraArray.from_cameras(raw).project(y_up).pixels,
                               CameraArray.from_cameras(list(take.info.cameras)).project(take.joints).pixels, atol=1e-9)
    assert not np.allclose(raw[0].R, take.info.cameras[0].R)
    mattes = np.stack([s.mattes for s in take.samples()])
    want = np.stack(made.mattes, axis=1)[:5] / 255.0
    assert mattes.shape == (5, 2, 24, 32) and np.abs(mattes - want).mean() < 0.02


def test_offsets_and_frame_step(tmp_path):
    made = Handmade(tmp_path, vicon=9, video=9, imu=9)
    base = read_sequence(tmp_path, "S2", "walking2", TotalCaptureOptions(pvh=False))
    opts = TotalCaptureOptions(pvh=False, offsets={"s2_walking2.imu": 2, "s2_walking2": 1}, frame_step=2)
    take = read_sequence(tmp_path, "S2", "walking2", opts)
    assert take.alignment.starts == {"video": 1, "vicon": 0, "imu": 2}
    assert take.num_frames == 4 and take.info.fps == 30.0  # IMU has 7 frames left: 0, 2, 4, 6
    np.testing.assert_allclose(take.joints, base.joints[0:8:2])
    np.testing.assert_allclose(take.imu_arrays()["gyro"], made.imu["gyro"][2:9:2], rtol=1e-7)
    first = next(take.samples())
    np.testing.assert_allclose(first.mattes, base.sample(1).mattes)
    with pytest.raises(ConfigError, match="offsets"):
        TotalCaptureOptions(offsets={"s2_walking2.audio": 1})
    assert hash(opts) == hash(TotalCaptureOptions(pvh=False, offsets={"s2_walking2": 1, "s2_walking2.imu": 2}, frame_step=2))


def test_calibration_estimated_from_motion(tmp_path):
    made = Handmade(tmp_path, vicon=60, video=3, imu=60)
    made.imu["orientation"][10, 3] = 0.0  # a dropout inside the calibration window is skipped
    made.write()
    for path in (made.paths()["ref"], made.paths()["bone"]):
        path.unlink()  # not needed when estimating
    assert any("calib_imu_ref" in m for m in discover(tmp_path).missing)
    with pytest.raises(InputFormatError, match="calib_imu_ref"):
        read_sequence(tmp_path, "S2", "walking2", TotalCaptureOptions(pvh=False))
    take = read_sequence(tmp_path, "S2", "walking2", TotalCaptureOptions(pvh=False, imu_calibration="estimate"))
    got = take.info.imu_calibration
    assert np.degrees(rotations.angle_between(got.ref, made.calibration.ref)).max() < 0.01
    assert np.degrees(rotations.angle_between(got.bone, made.calibration.bone)).max() < 0.01
    # A static stretch cannot separate R_iw from R_ib: refused, not garbage.
    static = Handmade(tmp_path / "static", vicon=20, video=3, imu=20)
    static.orientations[:] = static.orientations[:1]
    static.imu["orientation"][:] = static.imu["orientation"][:1]
    static.write()
    with pytest.raises(ConfigError, match="turn about one axis only.*no window of this take determines it"):
        read_sequence(tmp_path / "static", "S2", "walking2", TotalCaptureOptions(pvh=False, imu_calibration="estimate"))


def test_missing_files_are_reported(tmp_path):
    root = tmp_path / "a"
    made = Handmade(root)
    p = made.paths()
    p["ori"].unlink()
    (p["matte"] / "TC_S2_walking2_cam2.mp4").unlink()
    lines = discover(root).missing
    assert any("gt_skel_gbl_ori" in m for m in lines) and any("matte video of camera(s) 2" in m for m in lines)
    with pytest.raises(InputFormatError) as err:
        read_sequence(root, "S2", "walking2")
    assert "gt_skel_gbl_ori" in str(err.value) and "camera(s) 2" in str(err.value)
    with pytest.raises(InputFormatError, match="sequences found: S2/walking2"):
        read_sequence(root, "S3", "walking2")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(InputFormatError, match="no complete TotalCapture sequence"):
            import_totalcapture(root, tmp_path / "cache", progress=False)
    assert any("skipping S2 walking2" in str(w.message) for w in caught)
    Handmade(tmp_path / "b")
    with pytest.raises(ConfigError, match="has 2 cameras"):
        read_sequence(tmp_path / "b", "S2", "walking2", TotalCaptureOptions(cameras=(1, 3), pvh=False))
    # the same file twice: which one is meant is not guessed
    shutil.copy(made.paths()["pos"], tmp_path / "b" / "S2" / "gt_skel_gbl_pos.txt")
    (tmp_path / "b" / "S2" / "copy" / "walking2").mkdir(parents=True)
    shutil.copy(made.paths()["pos"], tmp_path / "b" / "S2" / "copy" / "walking2" / "gt_skel_gbl_pos.txt")
    with pytest.raises(InputFormatError, match="2 files for Vicon gt_skel_gbl_pos.txt"):
        read_sequence(tmp_path / "b", "S2", "walking2", TotalCaptureOptions(pvh=False))


def test_malformed_files_name_file_and_line(tmp_path):
    made = Handmade(tmp_path)
    p = made.paths()
    for key in ("aux", "sensors"):  # the AuxFields file is read when there is one
        lines = p[key].read_bytes().split(b"\r\n")
        p[key].write_bytes(b"\r\n".join(lines[:40]))  # truncated inside frame 3
        with pytest.raises(SensorFormatError, match=rf"{p[key].name}:40: frame 3 lacks the sensor line\(s\) of Pelvis, "):
            read_sequence(tmp_path, "S2", "walking2", TotalCaptureOptions(pvh=False))
        p[key].unlink()
    made.write()
    text = p["aux"].read_text().split("\n")
    row = next(i for i, line in enumerate(text) if line.startswith("R_Foot") and i > 20)
    fields = text[row].split("\t")
    fields[2] = "1.2.3"
    text[row] = "\t".join(fields)
    p["aux"].write_text("\n".join(text))
    with pytest.raises(SensorFormatError, match=rf"AuxFields.sensors:{row + 1}: sensor 'R_Foot': values must be numbers"):
        read_sequence(tmp_path, "S2", "walking2", TotalCaptureOptions(pvh=False))
    made.write()
    pos = p["pos"].read_text().split("\n")
    joints = pos[4].split("\t")  # line 5 of the file: header, blank line, frames 1-3
    joints[1] = "12,5 1 2"
    pos[4] = "\t".join(joints)
    p["pos"].write_text("\n".join(pos))
    with pytest.raises(MotionFormatError, match=r"gt_skel_gbl_pos.txt:5: joint Spine: values '12,5 1 2' are not numbers"):
        read_sequence(tmp_path, "S2", "walking2", TotalCaptureOptions(pvh=False))
    made.write()
    cal = p["cal"].read_text().split("\n")
    cal[3] = "40 forty 15.5 11.5"
    p["cal"].write_text("\n".join(cal))
    with pytest.raises(CalibrationFormatError, match=r"calibration.cal:4: .*non-numeric"):
        read_sequence(tmp_path, "S2", "walking2", TotalCaptureOptions(pvh=False))


def test_video_stream_seeks_to_the_same_frames(tmp_path):
    frames = [np.full((24, 32, 3), 10 * k, np.uint8) for k in range(20)]
    path = tmp_path / "TC_S1_rom1_cam1.mp4"
    _write_video(path, frames)
    with VideoStream(path) as v:
        sequential = [v.read(k) for k in range(20)]
    with VideoStream(path) as v:
        jumps = [v.read(k) for k in (17, 2, 19, 0, 8)]
        assert v.num_frames == 20 and v.native_size == (32, 24)
        with pytest.raises(InputFormatError, match="ends before frame 25"):
            v.read(25)
    for k, f in zip((17, 2, 19, 0, 8), jumps):
        np.testing.assert_array_equal(f, sequential[k])
    with VideoStream(path, (16, 12)) as v:
        grey = v.read(5, grey=True)
    assert grey.shape == (12, 16) and abs(float(matte_image(grey).mean()) - 50 / 255) < 0.02
    plate = estimate_clean_plate(path, None, 0, 20, 1, samples=32)
    np.testing.assert_array_equal(plate, np.median(np.stack(sequential), axis=0).astype(np.uint8))
    (tmp_path / "broken.mp4").write_bytes(b"not a video")
    with pytest.raises(InputFormatError, match="broken.mp4"):
        VideoStream(tmp_path / "broken.mp4")


# ---------------------------------------------------------------------- round trip through the exporter
@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    root = tmp_path_factory.mktemp("synthetic")
    spec = TakeSpec(name="t_walk", motion="procedural:walk?seconds=3&seed=1", seed=0, width=SIZE[0], height_px=SIZE[1],
                    frames=(0, FRAMES), imu_preset="harsh", detector="none", store_rgb=True,
                    placement="as_is")  # the matte IoU bound below was measured on this placement  # fmt: skip
    with TakeSynthesizer(spec) as synth:
        path = write_take(root / "t_walk.h5", synth)
        np.savez(root / "plates.npz", plates=synth.clean_plates())
    exported = {}
    for layout in ("distributed", "per_sequence"):
        out = root / layout
        export_totalcapture(path, out, subject="S1", layout=layout)
        exported[layout] = out
    return read_take(path), exported, root / "plates.npz"


@pytest.mark.parametrize("layout", ["distributed", "per_sequence"])
def test_round_trip_gives_the_same_take(synthetic, layout):
    ref, exported, _ = synthetic
    assert discover(exported[layout]).layout == layout
    take = read_sequence(exported[layout], "S1", "walking1", TotalCaptureOptions(pvh=False))
    info = take.info
    assert (info.name, info.source, info.subject, info.motion_type) == ("s1_walking1", "totalcapture", "S1", "walking1")
    assert take.num_frames == FRAMES and info.fps == 60.0
    assert np.abs(take.joints - ref.joints).max() < 1e-5
    imu = take.imu_arrays()
    for key in ("orientation", "acceleration", "gyro", "magnetometer"):
        want = getattr(ref, f"imu_{key}")
        np.testing.assert_allclose(imu[key], want, rtol=1e-6, atol=1e-6, equal_nan=True)
    np.testing.assert_array_equal(imu["valid"], ref.imu_valid)
    assert not ref.imu_valid.all()  # the harsh preset's dropouts went through as invalid
    # The files hold the real conventions (Vicon frames, offsets to them): the performer read back
    # is the Vicon skeleton, and in canonical frames its calibration and solve are the original's.
    np.testing.assert_allclose(info.imu_calibration.ref, ref.info.imu_calibration.ref, atol=1e-8)
    real, synth = performer(take), performer(ref)
    assert np.degrees(rotations.angle_between(real.rest.frames, Q_CANONICAL_TO_VICON)).max() < 1e-3
    assert np.degrees(rotations.angle_between(real.calibration(info.imu_calibration).bone,
                                              synth.calibration(ref.info.imu_calibration).bone)).max() < 1e-3
    np.testing.assert_allclose(real.body().offsets[1:], synth.body().offsets[1:], atol=2e-5)
    read_back = Take(info, None, take.joints, *(imu[k] for k in IMU_FIELDS),
                     joint_orientations=take.joint_orientations)
    orientation = TakeSolveConfig(method="orientation")
    assert np.abs(solve_take(read_back, orientation) - solve_take(ref, orientation)).max() < 1e-4
    for got, want in zip(info.cameras, ref.info.cameras):
        np.testing.assert_array_equal(got.R, want.R)
        np.testing.assert_array_equal(got.t, want.t)
        assert (got.fx, got.fy, got.cx, got.cy, got.k1, got.width, got.height) == (
            want.fx, want.fy, want.cx, want.cy, want.k1, want.width, want.height)  # fmt: skip
    mattes = np.stack([s.mattes for s in take.samples()])
    assert mattes.shape == ref.mattes.shape
    assert np.abs(mattes - ref.mattes).mean() < 0.005 and np.abs(mattes - ref.mattes).max() < 0.25  # mp4v
    assert ref.mattes.mean() > 0.005
    assert info.attrs["pvh_channels"] == ["matte"] and "matte channel only" in info.attrs["semantic"]


def _detections_npz(ref, path):
    """The true joints projected into every view, confidence 0.9, as a detections npz."""
    pixels = _projected_tc17(ref, ref.info.cameras)
    np.savez(path, pixels=pixels, confidence=np.full(pixels.shape[:3], 0.9), frames=np.arange(FRAMES))
    return pixels


def test_cache_same_schema_and_reuse(synthetic, tmp_path):
    ref, exported, _ = synthetic
    cache = tmp_path / "cache"
    _detections_npz(ref, tmp_path / "det.npz")
    options = TotalCaptureOptions(cameras=(1, 3, 5, 7), detections=str(tmp_path / "det.npz"), max_frames=6)
    [path] = import_totalcapture(exported["distributed"], cache, [("S1", "walking1")], options, progress=False)
    assert path == cache / "s1_walking1.h5"
    take = read_take(path)
    assert take.info.source == "totalcapture" and take.info.num_views == 4 and take.num_frames == 6
    assert take.info.semantic_channels == GROUPS and take.semantic.shape == (6, 4, 5, SIZE[1], SIZE[0])
    assert [c.name for c in take.info.cameras] == ["cam1", "cam3", "cam5", "cam7"]
    assert np.abs(take.joints - ref.joints[:6]).max() < 1e-5
    assert np.abs(take.mattes - ref.mattes[:6, [0, 2, 4, 6]]).mean() < 0.005
    volume, centres = read_pvh(path)  # matte + 5 semantic channels
    assert volume.shape == (6, 6, 30, 30, 30) and volume[:, 0].max() > 0.5 and np.isfinite(centres).all()
    stamp = path.stat().st_mtime_ns
    again = import_totalcapture(exported["distributed"], cache, ["s1_walking1"], options, progress=False)
    assert again == [path] and path.stat().st_mtime_ns == stamp  # reused
    halved = import_totalcapture(exported["distributed"], cache, ["S1/walking1"],
                                 TotalCaptureOptions(cameras=(1, 3, 5, 7), frame_step=2, pvh=False), progress=False)
    assert halved == [path] and read_take(path).num_frames == FRAMES // 2  # other options: rewritten
    with h5py.File(path) as f:
        assert json.loads(f.attrs["attrs"])["options"]["frame_step"] == 2
    with pytest.raises(InputFormatError, match="no files of S4 walking2"):
        import_totalcapture(exported["distributed"], cache, ["s4_walking2"], progress=False)
    assert parse_sequence("S4/acting3") == ("S4", "acting3") == parse_sequence(("s4", "Acting3"))


def test_downscale_scales_the_cameras(synthetic):
    ref, exported, _ = synthetic
    take = read_sequence(exported["per_sequence"], "S1", "walking1", TotalCaptureOptions(width=32, pvh=False))
    sample = take.sample(4)
    assert sample.mattes.shape == (8, 24, 32)
    big = CameraArray.from_cameras(list(ref.info.cameras)).project(ref.joints[4]).pixels
    small = CameraArray.from_cameras(list(take.info.cameras)).project(ref.joints[4]).pixels
    np.testing.assert_allclose(small, (big + 0.5) * 0.5 - 0.5, atol=1e-9)
    # the shrunk matte is the shrunk stored matte (area average), within compression error
    want = np.stack([cv2.resize(m, (32, 24), interpolation=cv2.INTER_AREA) for m in ref.mattes[4]])
    assert np.abs(sample.mattes - want).mean() < 0.01


def test_background_subtraction_mattes(synthetic):
    ref, exported, plates = synthetic
    given = read_sequence(exported["distributed"], "S1", "walking1",
                          TotalCaptureOptions(matte="subtract", clean_plate=str(plates), pvh=False, rgb=True,
                                              subtraction_threshold=0.05, subtraction_presmooth=0.0))
    sample = given.sample(5)
    config = SubtractionConfig(threshold=0.05, presmooth=0.0)
    np.testing.assert_allclose(sample.mattes, background_subtraction_matte(sample.rgb, np.load(plates)["plates"], config=config))
    a, b = sample.mattes > 0.5, ref.mattes[5] > 0.5
    assert (a & b).sum() / (a | b).sum() > 0.4  # 0.5 measured: tiny 64x48 renders through mp4v
    estimated = read_sequence(exported["distributed"], "S1", "walking1", TotalCaptureOptions(matte="subtract", pvh=False))
    with VideoStream(exported["distributed"] / "S1" / "video" / "walking1" / "TC_S1_walking1_cam2.mp4") as video:
        frames = [video.read(k) for k in range(FRAMES)]
    np.testing.assert_array_equal(estimated.clean_plates()[1], np.median(np.stack(frames), axis=0).astype(np.uint8))


def _projected_tc17(take_ref, cameras):
    joints = take_ref.joints[:, [TC21.index(n) for n in TC17]]
    return CameraArray.from_cameras(list(cameras)).project(joints).pixels  # (V, T, 17, 2)


def test_semantic_channels_from_npz_and_openpose(synthetic, tmp_path):
    ref, exported, _ = synthetic
    npz = tmp_path / "det.npz"
    pixels = _detections_npz(ref, npz)
    take = read_sequence(exported["distributed"], "S1", "walking1", TotalCaptureOptions(detections=str(npz), pvh=False))
    assert take.info.semantic_channels == GROUPS and take.info.attrs["pvh_channels"] == ["matte", *GROUPS]
    sample = take.sample(3)
    assert sample.semantic.shape == (8, 5, SIZE[1], SIZE[0])
    u, v = np.rint(pixels[0, 3, TC17.index("Hips")]).astype(int)
    assert 1 <= u < SIZE[0] - 1 and 1 <= v < SIZE[1] - 1
    assert sample.semantic[0, GROUPS.index("head_torso"), v - 1 : v + 2, u - 1 : u + 2].max() > 0.5
    # The synthetic [vision] options apply alike: wider beliefs; frame 7 of the OpenPose run below
    # has no detections, so with "abstain" every camera abstains (1 everywhere) instead of 0.
    wide = read_sequence(exported["distributed"], "S1", "walking1",
                         TotalCaptureOptions(detections=str(npz), pvh=False, semantic_sigma=3.0, semantic_missing="abstain"))
    head = GROUPS.index("head_torso")
    assert (wide.sample(3).semantic[:, head] > 0.5).sum() > 2 * (sample.semantic[:, head] > 0.5).sum()
    # OpenPose: one folder per camera, BODY_25 keypoints; frame 7 has no file (nothing detected).
    body25 = {"MidHip": "Hips", "Neck": "Neck", "RShoulder": "RightArm", "RElbow": "RightForeArm", "RWrist": "RightHand",
              "LShoulder": "LeftArm", "LElbow": "LeftForeArm", "LWrist": "LeftHand", "RHip": "RightUpLeg",
              "RKnee": "RightLeg", "RAnkle": "RightFoot", "LHip": "LeftUpLeg", "LKnee": "LeftLeg", "LAnkle": "LeftFoot",
              "Nose": "Head", "REar": "Head", "LEar": "Head"}  # fmt: skip
    from synthcap.vision.openpose import BODY25

    folder = tmp_path / "openpose"
    for cam in range(8):
        (folder / f"cam{cam + 1}").mkdir(parents=True)
        for t in range(FRAMES):
            if t == 7:
                continue
            flat = []
            for name in BODY25:
                joint = body25.get(name)
                flat += [*pixels[cam, t, TC17.index(joint)], 0.9] if joint else [0.0, 0.0, 0.0]
            doc = {"version": 1.3, "people": [{"pose_keypoints_2d": [float(x) for x in flat]}]}
            (folder / f"cam{cam + 1}" / f"TC_S1_walking1_cam{cam + 1}_{t:012d}_keypoints.json").write_text(json.dumps(doc))
    op = read_sequence(exported["distributed"], "S1", "walking1", TotalCaptureOptions(detections=str(folder), pvh=False))
    table = op.detections
    assert list(table.frames) == [t for t in range(FRAMES) if t != 7]
    limbs = [TC17.index(n) for n in TC17 if n not in ("Spine1", "Spine3")]
    np.testing.assert_allclose(table.pixels[:, 3][:, limbs], pixels[:, 3][:, limbs], atol=1e-9)
    assert op.sample(7).semantic.max() == 0.0 and op.sample(6).semantic.max() > 0.8
    abstaining = read_sequence(exported["distributed"], "S1", "walking1",
                               TotalCaptureOptions(detections=str(folder), pvh=False, semantic_missing="abstain"))
    assert abstaining.sample(7).semantic.min() == 1.0
    with pytest.raises(ConfigError, match="semantic_sigma"):
        TotalCaptureOptions(semantic_sigma=0.0)
    shutil.rmtree(folder / "cam2")
    with pytest.raises(InputFormatError, match="no OpenPose folder for camera"):
        read_sequence(exported["distributed"], "S1", "walking1",
                      TotalCaptureOptions(detections=str(folder), cameras=(1, 2), pvh=False))


def test_import_command(synthetic, tmp_path, capsys):
    _, exported, _ = synthetic
    parser = argparse.ArgumentParser(prog="synthcap")
    add_import_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["import-totalcapture", str(exported["distributed"]), "--out", str(tmp_path), "--list"])
    assert args.func(args) == 0
    assert "S1 walking1" in capsys.readouterr().out
    args = parser.parse_args(["import-totalcapture", str(exported["per_sequence"]), "--out", str(tmp_path / "c"),
                              "--cameras", "2,4", "--width", "32", "--no-pvh", "--offset", "s1_walking1.imu=1"])  # fmt: skip
    assert args.func(args) == 0
    take = read_take(tmp_path / "c" / "s1_walking1.h5")
    assert take.mattes.shape == (FRAMES - 1, 2, 24, 32) and take.info.attrs["alignment"]["starts"]["imu"] == 1
    assert "wrote       1 take file(s)" in capsys.readouterr().out


def test_symlinked_rearrangement_is_one_copy(tmp_path):
    made = Handmade(tmp_path / "data")
    p = made.paths()
    view = tmp_path / "data" / "links" / "s2" / "walking2"  # a per-sequence view of the same files, by links
    (view / "mattes").mkdir(parents=True)
    for key in ("pos", "ori", "sensors", "aux", "ref", "bone"):
        (view / p[key].name).symlink_to(p[key])
    for k in (1, 2):
        (view / "mattes" / f"TC_S2_walking2_cam{k}.mp4").symlink_to(p["matte"] / f"TC_S2_walking2_cam{k}.mp4")
    (tmp_path / "data" / "S2" / "loop").symlink_to(tmp_path / "data")  # a cycle is walked once
    index = discover(tmp_path / "data")
    assert index.sequences == [("S2", "walking2")] and index.missing == []
    assert read_sequence(index, "S2", "walking2", TotalCaptureOptions(pvh=False)).num_frames == 5
