"""The motion-format registry: recognition, importer options, name tables, the folder scan, a
format added by registration, and CMU cgspeed's synthetic T-pose frame (issue 16)."""

from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np
import pytest

from synthcap.errors import ConfigError, MotionFormatError
from synthcap.motion import bvh, formats
from synthcap.motion.joint_sets import find_name_table
from synthcap.motion.sources import load_motion
from synthcap.motion.totalcapture_gt import write_totalcapture_gt

MOCAP = Path(__file__).resolve().parents[1].parent / "shared" / "mocap"
DM_TRAJECTORIES = Path(__import__("dm_control").__file__).parent / "locomotion" / "mocap" / "test_trajectories.h5"
CMU_CLIPS = ("cmu_02_03.bvh", "cmu_09_08.bvh", "cmu_16_49.bvh")
OTHER_CLIPS = ("freebvh.bvh", "mocapbank_30hz.bvh", "pymo_walk_120hz.bvh")
needs_data = pytest.mark.skipif(not MOCAP.exists(), reason="shared mocap folder missing")


@pytest.fixture
def tc_take(tmp_path):
    """A TotalCapture take folder (the real file layout) written from a procedural walk."""
    positions, orientations = load_motion("procedural:walk?seconds=3&seed=1").global_transforms()
    take = tmp_path / "S1" / "walking2"
    take.mkdir(parents=True)
    write_totalcapture_gt((positions[:, :21], orientations[:, :21]), *(take / n for n in formats.TOTALCAPTURE_GT_FILES))
    return take


# ---------------------------------------------------------------------- recognition
@needs_data
def test_each_source_kind_is_recognised_by_its_format(tc_take, tmp_path):
    amc, asf = tmp_path / "walk.amc", tmp_path / "body.asf"
    amc.write_text(":FULLY-SPECIFIED\n")
    cases = {
        "procedural:walk?seconds=3": "procedural",
        str(MOCAP / "cmu_09_08.bvh"): "bvh",
        str(amc): "asf_amc",
        f"{asf}:{amc}": "asf_amc",
        f"{DM_TRAJECTORIES}#cmuv2019_002": "dm_cmu",
        str(tc_take): "totalcapture",
        str(tc_take / "gt_skel_gbl_ori.txt"): "totalcapture",
    }
    for source, name in cases.items():
        fmt, ref = formats.recognise(source)
        assert fmt.name == name, source
    fmt, ref = formats.recognise(f"{asf}:{amc}")
    assert (ref.companion, ref.path) == (asf, amc)
    assert formats.recognise(f"{DM_TRAJECTORIES}#cmuv2019_002")[1].fragment == "cmuv2019_002"


@needs_data
def test_source_files_are_the_files_the_format_reads(tc_take, tmp_path):
    amc, skeleton = tmp_path / "walk.amc", tmp_path / "body.asf"
    amc.write_text(":FULLY-SPECIFIED\n")
    skeleton.write_text(":version 1.10\n")
    bvh = MOCAP / "cmu_09_08.bvh"
    assert formats.source_files(str(bvh)) == (bvh,)
    assert formats.source_files(str(amc)) == (skeleton, amc)  # the only .asf beside it
    assert formats.source_files(str(tc_take)) == tuple(tc_take / n for n in formats.TOTALCAPTURE_GT_FILES)
    assert formats.source_files(f"{DM_TRAJECTORIES}#cmuv2019_002") == (DM_TRAJECTORIES,)
    assert formats.source_files("procedural:walk") == ()
    assert formats.source_files(str(tmp_path / "missing.bvh")) == ()


def test_importer_options_are_the_readers_parameters_after_its_inputs():
    assert formats.BVH.options == ("units", "up", "name_table", "skip_frames", "translation_tolerance", "position_channels")
    assert formats.ASF_AMC.options == ("fps", "length_unit_m")
    assert formats.DM_CMU.options == ("walker",)
    assert formats.TOTALCAPTURE.options == ("fps", "check_rigid")
    with pytest.raises(ConfigError, match=r"importer options \['units'\] do not apply to TotalCapture sources"):
        formats.TOTALCAPTURE.read(formats.SourceRef("x", Path("x")), {"units": "cm"})
    with pytest.raises(ConfigError, match=r"\['length_unit_m'\] do not apply to BVH sources \(accepted: units, up"):
        load_motion(MOCAP / "mocapbank_30hz.bvh", fps=None, length_unit_m=1.0)


def test_suffixes_markers_and_the_message_come_from_the_registry():
    assert formats.motion_suffixes() == (".bvh", ".amc", ".h5", ".hdf5")
    assert formats.folder_markers() == ("gt_skel_gbl_pos.txt",)
    text = formats.describe_sources()
    assert text.startswith(".bvh, .amc (+ .asf), .h5 / .hdf5") and text.endswith("or 'procedural:<kind>'")


def test_missing_and_unknown_sources_name_the_file(tmp_path):
    with pytest.raises(MotionFormatError, match=r"nowhere\.bvh: no such motion file or folder"):
        formats.check_source(tmp_path / "nowhere.bvh")
    odd = tmp_path / "clip.fbx"
    odd.write_text("x")
    with pytest.raises(MotionFormatError, match=r"clip\.fbx: unknown motion file kind '\.fbx'; expected \.bvh"):
        formats.check_source(odd)
    with pytest.raises(ConfigError, match="unknown kind 'dance'"):
        formats.check_source("procedural:dance")
    assert formats.check_source("procedural:walk?seconds=3&seed=2") is formats.PROCEDURAL
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(MotionFormatError, match="TotalCapture ground truth file missing"):
        load_motion(empty)  # a folder: the folder format reads it and names the missing file


@needs_data
def test_every_format_names_its_rig_through_one_of_its_own_tables(tc_take):
    samples = {
        formats.PROCEDURAL: "procedural:walk?seconds=3",
        formats.DM_CMU: str(DM_TRAJECTORIES),
        formats.TOTALCAPTURE: str(tc_take),
    }
    for fmt, source in samples.items():
        names = load_motion(source, fps=None).skeleton.names
        table = fmt.name_table(names)
        assert table.rig in fmt.name_tables and table is find_name_table(names), fmt.name
    for clip, rig in zip(CMU_CLIPS + OTHER_CLIPS, ("cmu_bvh",) * 3 + ("mixamo", "mocapbank", "pymo")):
        names = load_motion(MOCAP / clip, fps=None).skeleton.names
        assert formats.BVH.name_table(names).rig == rig and rig in formats.BVH.name_tables


# ---------------------------------------------------------------------- the folder scan
@needs_data
def test_folder_scan_lists_motion_files_and_take_folders_not_their_members(tc_take, tmp_path):
    top = formats.find_motion_files(MOCAP)
    assert [Path(p).name for p in top] == sorted(CMU_CLIPS + OTHER_CLIPS)
    everything = formats.find_motion_files(MOCAP, recursive=True)
    assert len(everything) == 6 + 174 and all(formats.is_motion_file(p) for p in everything)
    (tmp_path / "notes.txt").write_text("not motion")
    assert formats.find_motion_files(tmp_path, recursive=True) == [str(tc_take)]
    assert formats.is_motion_folder(tc_take) and not formats.is_motion_file(tc_take / "gt_skel_gbl_pos.txt")
    assert not formats.is_motion_source(tmp_path / "notes.txt")


# ---------------------------------------------------------------------- adding a format
def load_bvh_gz(path: str | Path, units: str | float | None = None, up: str | None = None):
    """A gzip-compressed BVH file (how mocap archives often ship clips), read by the BVH parser."""
    text = gzip.decompress(Path(path).read_bytes()).decode("utf-8")
    return bvh.parse_bvh_text(text, str(path), units=units, up=up)


@needs_data
def test_a_format_added_by_one_registry_entry_loads_through_load_motion(tmp_path):
    clip = tmp_path / "mocapbank.bvhz"
    clip.write_bytes(gzip.compress((MOCAP / "mocapbank_30hz.bvh").read_bytes()))
    entry = formats.MotionFormat("bvh_gzip", "gzip BVH", load_bvh_gz, suffixes=(".bvhz",),
                                 name_tables=("mocapbank",), accepts=".bvhz (gzip BVH)")
    with pytest.raises(MotionFormatError, match="unknown motion file kind '.bvhz'"):
        load_motion(clip)
    formats.register_format(entry)
    try:
        assert formats.find_motion_files(tmp_path) == [str(clip)] and ".bvhz" in formats.motion_suffixes()
        assert ".bvhz (gzip BVH)" in formats.describe_sources()
        motion = load_motion(clip, units="cm")
        reference = load_motion(MOCAP / "mocapbank_30hz.bvh", units="cm")
        assert motion.num_frames == reference.num_frames == 2 * 455 - 1 and motion.fps == 60
        np.testing.assert_array_equal(motion.rotations, reference.rotations)
        np.testing.assert_array_equal(motion.root_positions, reference.root_positions)
        assert entry.name_table(motion.skeleton.names).rig == "mocapbank"
        with pytest.raises(ConfigError, match=r"\['skip_frames'\] do not apply to gzip BVH sources \(accepted: units, up\)"):
            load_motion(clip, skip_frames=0)
        with pytest.raises(ConfigError, match="'bvh_gzip' is registered already"):
            formats.register_format(entry)
        with pytest.raises(ConfigError, match=r"suffix '\.bvh' is 'bvh''s already"):
            formats.register_format(formats.MotionFormat("bvh2", "BVH again", bvh.load_bvh, suffixes=(".BVH",)))
    finally:
        formats.unregister_format("bvh_gzip")
    assert ".bvhz" not in formats.motion_suffixes()
    with pytest.raises(ConfigError, match="no motion format 'bvh_gzip'"):
        formats.unregister_format("bvh_gzip")


# ---------------------------------------------------------------------- CMU cgspeed's T-pose frame
@needs_data
def test_the_synthetic_tpose_frame_is_found_in_the_cgspeed_clips_only():
    for clip in CMU_CLIPS:
        assert bvh.synthetic_tpose_frames(bvh.read_bvh(MOCAP / clip)) == 1, clip
    bandai = sorted((MOCAP / "bandai1").glob("*.bvh"))[::12]
    for path in [MOCAP / c for c in OTHER_CLIPS] + bandai:
        assert bvh.synthetic_tpose_frames(bvh.read_bvh(path)) == 0, path.name
    raw = bvh.read_bvh(MOCAP / "cmu_09_08.bvh")
    first = raw.values[0, 3:]  # SOURCES.md: integers only, the T-pose Hahne added
    assert set(np.unique(first)) <= {-21.0, -16.0, -8.0, 0.0, 8.0, 11.0, 21.0}


@needs_data
@pytest.mark.parametrize("clip", CMU_CLIPS)
def test_load_motion_drops_the_cgspeed_tpose_frame_and_skip_frames_overrides(clip):
    path = MOCAP / clip
    everything = bvh.load_bvh(path, skip_frames=0)
    motion = load_motion(path, fps=None)
    assert motion.num_frames == everything.num_frames - 1 == bvh.import_bvh(path).motion.num_frames
    assert bvh.import_bvh(path).skipped_frames == 1
    np.testing.assert_array_equal(motion.rotations, everything.rotations[1:])
    np.testing.assert_array_equal(bvh.load_bvh(path, skip_frames=1).rotations, motion.rotations)
    assert bvh.load_bvh(path, skip_frames=2).num_frames == everything.num_frames - 2
    with pytest.raises(ConfigError, match="skip_frames must be None or a whole number"):
        bvh.load_bvh(path, skip_frames=True)


@needs_data
def test_replay_cli_and_generate_see_the_same_first_captured_frame(capsys):
    from synthcap.cli import main
    from synthcap.synth.synthesis import TakeSpec, load_take_motion

    path = MOCAP / "cmu_09_08.bvh"
    assert main(["replay", str(path)]) == 0
    assert "frames      64 at 60 Hz" in capsys.readouterr().out  # 128 captured frames at 120 Hz
    take = load_take_motion(TakeSpec("t", str(path), seed=1, placement="as_is"))
    np.testing.assert_allclose(take.rotations[0], load_motion(path).rotations[0], atol=1e-12)
    assert take.num_frames == 64


@needs_data
def test_a_generated_cgspeed_take_starts_on_captured_motion_with_physical_imu_readings():
    """Issue 16: the T-pose frame made the first IMU frames of a take read 263 m/s^2 (the
    xsens range; 1100+ m/s^2 ideal). The take now starts on captured frame 2 of the file."""
    from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer

    path = MOCAP / "cmu_02_03.bvh"
    spec = TakeSpec("jog", str(path), seed=3, rig="human36m", width=32, height_px=32, imu_preset="ideal")
    with TakeSynthesizer(spec) as synth:
        accel = np.stack([np.linalg.norm(synth.sample(t).imu_acceleration, axis=-1) for t in range(3)])
        names = synth.readings.names
        first_pose = synth.motion.rotations[0, 1:]  # local rotations below the (placed) root
    trunk = [names.index(n) for n in ("Pelvis", "Sternum", "Head")]
    assert accel[:, trunk].max() < 25.0  # m/s^2: a jogging trunk; 37-125 with the T-pose frame
    assert accel.max() < 100.0  # feet at push-off included; 1100-1270 with the T-pose frame
    file_frames = bvh.load_bvh(path, skip_frames=0)
    np.testing.assert_allclose(first_pose, file_frames.rotations[1, 1:], atol=1e-12)  # captured frame 2
    angle = 2 * np.degrees(np.arccos(np.clip(np.abs(np.sum(first_pose * file_frames.rotations[0, 1:], -1)), 0, 1)))
    assert angle.max() > 30.0  # far from the T-pose in some joint
