"""load_motion picks the right importer for every kind of source; the replay CLI runs on each."""

from pathlib import Path

import numpy as np
import pytest

from synthcap.cli import main
from synthcap.errors import MotionFormatError
from synthcap.motion.sources import load_motion
from synthcap.motion.totalcapture_gt import write_totalcapture_gt

MOCAP = Path(__file__).resolve().parents[1].parent / "shared" / "mocap"
DM_TRAJECTORIES = Path(__import__("dm_control").__file__).parent / "locomotion" / "mocap" / "test_trajectories.h5"


def test_bvh_source_resamples_to_60hz():
    motion = load_motion(MOCAP / "mocapbank_30hz.bvh")
    assert motion.fps == 60 and motion.num_frames == 2 * 455 - 1
    raw = load_motion(MOCAP / "mocapbank_30hz.bvh", fps=None)
    assert raw.fps == 30 and raw.num_frames == 455


def test_dm_trajectory_source_with_and_without_clip_id():
    first = load_motion(DM_TRAJECTORIES, fps=None)
    named = load_motion(f"{DM_TRAJECTORIES}#cmuv2019_002", fps=None)
    assert first.fps == 20 and named.num_frames > 0
    assert not np.array_equal(first.root_positions[:5], named.root_positions[:5])


def test_totalcapture_folder_and_file_sources(tmp_path):
    walk = load_motion("procedural:walk?seconds=3&seed=1")
    positions, orientations = walk.global_transforms()
    take = tmp_path / "S1" / "walking2"
    take.mkdir(parents=True)
    write_totalcapture_gt((positions[:, :21], orientations[:, :21]), take / "gt_skel_gbl_pos.txt", take / "gt_skel_gbl_ori.txt")
    from_folder = load_motion(take)
    from_file = load_motion(take / "gt_skel_gbl_ori.txt")
    np.testing.assert_array_equal(from_folder.rotations, from_file.rotations)
    np.testing.assert_allclose(from_folder.joint_positions(), positions[:, :21], atol=2e-3)


def test_procedural_source_parameters_are_used():
    a = load_motion("procedural:random?seconds=1.5&seed=4")
    b = load_motion("procedural:random?seconds=1.5&seed=5")
    assert a.num_frames == b.num_frames == 90
    assert not np.allclose(a.rotations, b.rotations)


@pytest.mark.parametrize(
    "source,match",
    [
        ("missing_clip.bvh", "no such motion file"),
        ("procedural:walk?seconds", "malformed query"),
        ("procedural:walk?seed=x", r"key 'seed' must be a whole number in \[0, 4294967295\], got 'x'"),
    ],
)
def test_bad_sources_name_the_problem(tmp_path, source, match):
    with pytest.raises(Exception, match=match):
        load_motion(tmp_path / source if source.endswith(".bvh") else source)


def test_unknown_kind_and_ambiguous_asf(tmp_path):
    odd = tmp_path / "motion.fbx"
    odd.write_text("x")
    with pytest.raises(MotionFormatError, match=r"motion\.fbx.*unknown motion file kind"):
        load_motion(odd)
    amc = tmp_path / "walk.amc"
    amc.write_text(":FULLY-SPECIFIED\n:DEGREES\n")
    with pytest.raises(MotionFormatError, match="which ASF skeleton"):
        load_motion(amc)


def test_replay_cli_prints_summary_and_writes_joints(tmp_path, capsys):
    out = tmp_path / "joints.npz"
    assert main(["replay", str(MOCAP / "cmu_09_08.bvh"), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    # 128 captured frames at 120 Hz (the synthetic T-pose frame 1 of the cgspeed file is dropped)
    assert "frames      64 at 60 Hz" in text and "max |MuJoCo - numpy FK|" in text
    with np.load(out) as data:
        assert data["tc17_positions"].shape == (64, 17, 3)
        assert data["tc16_positions"].shape == (64, 16, 3)


def test_replay_cli_reports_bad_file_without_traceback(tmp_path, capsys):
    bad = tmp_path / "broken.bvh"
    bad.write_text((MOCAP / "cmu_09_08.bvh").read_text()[:6000])
    assert main(["replay", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "broken.bvh" in err and "error" in err
