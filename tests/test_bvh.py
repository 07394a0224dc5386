"""BVH import: every shared clip, an independent forward kinematics, synthetic edge cases, bad input."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from synthcap.errors import ConfigError, MotionFormatError
from synthcap.motion import bvh
from synthcap.motion.resample import resample

MOCAP = Path(__file__).resolve().parents[1].parent / "shared" / "mocap"
BANDAI = sorted((MOCAP / "bandai1").glob("*.bvh"))

# file -> (units the detector must pick, frame rate)
SHARED = {
    "cmu_02_03.bvh": ("cmu", 120.0),
    "cmu_09_08.bvh": ("cmu", 120.0),
    "cmu_16_49.bvh": ("cmu", 120.0),
    "freebvh.bvh": ("cm", 30.0),
    "mocapbank_30hz.bvh": ("cm", 30.0),
    "pymo_walk_120hz.bvh": ("inch", 120.0),
}
C = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # Y-up file -> Z-up world, written out here


def declared_frames(path: Path) -> int:
    return int(re.search(r"Frames:\s*(\d+)", path.read_text()).group(1))


def head_and_feet_z(motion) -> tuple[float, float]:
    names = motion.skeleton.names
    pos = motion.joint_positions()[0]
    bare = [n.rsplit(":", 1)[-1] for n in names]
    head = next(i for i, n in enumerate(bare) if n == "Head")
    feet_names = ("LeftFoot", "RightFoot", "Foot_L", "Foot_R", "LeftAnkle", "RightAnkle")
    feet = [i for i, n in enumerate(bare) if n in feet_names]
    assert len(feet) == 2
    return pos[head, 2], pos[feet, 2].min()


@pytest.mark.skipif(not MOCAP.exists(), reason="shared mocap folder missing")
@pytest.mark.parametrize("name", sorted(SHARED))
def test_shared_clip_imports(name):
    path = MOCAP / name
    units, fps = SHARED[name]
    result = bvh.import_bvh(path)
    motion = result.motion
    assert result.units == units and result.up == "y"
    tpose = 1 if name.startswith("cmu_") else 0  # cgspeed's synthetic first frame is dropped
    assert result.skipped_frames == tpose and motion.num_frames == declared_frames(path) - tpose
    assert motion.fps == fps
    assert 1.4 <= result.height_m <= 2.1
    head_z, feet_z = head_and_feet_z(motion)
    assert head_z - feet_z > 1.0  # Z up, metres: head well above the feet in frame 0
    ends = [n for n, e in zip(motion.skeleton.names, motion.skeleton.is_end_site) if e]
    assert ends and all(n.endswith("_End") for n in ends)
    assert np.allclose(motion.rotations[:, motion.skeleton.is_end_site], [1, 0, 0, 0])
    at60 = resample(motion, 60.0)
    assert at60.fps == 60.0
    assert abs(at60.num_frames - ((motion.num_frames - 1) / fps * 60 + 1)) <= 1


@pytest.mark.skipif(not BANDAI, reason="bandai1 clips missing")
def test_all_bandai_clips_import():
    assert len(BANDAI) == 174
    for path in BANDAI:
        result = bvh.import_bvh(path)
        motion = result.motion
        assert (result.units, result.up, result.merged_root) == ("cm", "y", "joint_Root"), path.name
        assert result.position_channels == "replace"
        assert motion.skeleton.names[0] == "Hips" and motion.skeleton.num_joints == 21 + 5  # joints below joint_Root + End Sites
        assert motion.num_frames == declared_frames(path), path.name
        assert motion.fps == 30.0
        assert 1.4 <= result.height_m <= 2.1
        head_z, feet_z = head_and_feet_z(motion)
        assert head_z - feet_z > 0.8, path.name  # bowing / crouching starts still have the head up
    assert resample(motion, 60.0).fps == 60.0


# ----------------------------------------------------------------------------- independent FK


def axis_matrix(axis: str, deg: np.ndarray) -> np.ndarray:
    """``(T, 3, 3)`` rotations about one axis, written out from the definitions."""
    a = np.deg2rad(deg)
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(a), np.zeros_like(a)
    rows = {
        "X": [[one, zero, zero], [zero, c, -s], [zero, s, c]],
        "Y": [[c, zero, s], [zero, one, zero], [-s, zero, c]],
        "Z": [[c, -s, zero], [s, c, zero], [zero, zero, one]],
    }[axis]
    return np.moveaxis(np.array(rows), [0, 1], [-2, -1])


def reference_positions(raw: bvh.BvhFile, scale: float) -> np.ndarray:
    """World positions (T, J, 3), metres, Z up, by matrices straight from the raw channels:
    translation = position channels where present (else OFFSET), R = product of the axis
    rotations in channel order."""
    t = raw.values.shape[0]
    starts = raw.channel_starts()
    glob_r, glob_p = [], []
    for j, joint in enumerate(raw.joints):
        trans = np.tile(joint.offset, (t, 1))
        rot = np.tile(np.eye(3), (t, 1, 1))
        for k, ch in enumerate(joint.channels):
            col = raw.values[:, starts[j] + k]
            if ch.endswith("position"):
                trans[:, "XYZ".index(ch[0])] = col
            else:
                rot = rot @ axis_matrix(ch[0], col)
        if joint.parent < 0:
            glob_p.append(trans)
            glob_r.append(rot)
        else:
            pr, pp = glob_r[joint.parent], glob_p[joint.parent]
            glob_p.append(pp + np.einsum("tij,tj->ti", pr, trans))
            glob_r.append(pr @ rot)
    return np.stack(glob_p, axis=1) * scale @ C.T


@pytest.mark.skipif(not MOCAP.exists(), reason="shared mocap folder missing")
@pytest.mark.parametrize(
    # dash_normal: joint_Root itself moves; bow_active: it stays at the origin
    "rel", sorted(SHARED) + ["bandai1/dataset-1_dash_normal_001.bvh", "bandai1/dataset-1_bow_active_001.bvh"]
)
def test_forward_kinematics_matches_matrix_reference(rel):
    raw = bvh.read_bvh(MOCAP / rel)
    result = bvh.convert_bvh(raw)
    got = result.motion.joint_positions()
    want = reference_positions(raw, result.scale)[result.skipped_frames:]
    ref_names = [j.name for j in raw.joints]
    idx = [ref_names.index(n) for n in result.motion.skeleton.names]
    assert np.abs(got - want[:, idx]).max() < 1e-9


@pytest.mark.skipif(not BANDAI, reason="bandai1 clips missing")
def test_bandai_position_channels_equal_offsets():
    """The data behind 'position channels replace OFFSET': on Bandai they equal the OFFSETs."""
    raw = bvh.read_bvh(BANDAI[0])
    starts = raw.channel_starts()
    checked = 0
    for j, joint in enumerate(raw.joints[2:], start=2):  # below joint_Root and Hips
        if joint.is_end_site:
            continue
        cols = [starts[j] + joint.channels.index(f"{a}position") for a in "XYZ"]
        assert np.abs(raw.values[:, cols] - joint.offset).max() < 1e-4, joint.name
        checked += 1
    assert checked == 20


# ----------------------------------------------------------------------------- synthetic texts


def chain_text(order_a: str, angles_a: str, frames: int = 1) -> str:
    """Root (positions 1 2 3, Ry 90) - joint A (OFFSET 0 0 10, rotation order ``order_a``) - end."""
    channels = " ".join(f"{a}rotation" for a in order_a)
    line = f"1 2 3 0 0 90 {angles_a}"
    return (
        "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n"
        "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
        "  JOINT A\n  {\n    OFFSET 0 0 10\n"
        f"    CHANNELS {len(order_a)} {channels}\n"
        "    End Site\n    {\n      OFFSET 0 0 10\n    }\n  }\n}\n"
        f"MOTION\nFrames: {frames}\nFrame Time: 0.01\n" + (line + "\n") * frames
    )


@pytest.mark.parametrize(
    "order, angles, end_file",
    [
        # A = Rz(90) Rx(90): (0,0,10) -> (10,0,0); root Ry(90) turns it to (0,0,-10)
        ("ZXY", "90 90 0", (11.0, 2.0, -7.0)),
        # A = Rx(90) Rz(90): (0,0,10) -> (0,-10,0); root Ry(90) leaves it
        ("XYZ", "90 0 90", (11.0, -8.0, 3.0)),
    ],
)
def test_rotation_convention_by_hand(order, angles, end_file):
    motion = bvh.parse_bvh_text(chain_text(order, angles), units="cm", up="y")
    pos = motion.joint_positions()[0]
    # file (cm, Y up): root (1,2,3); A = root + Ry(90) (0,0,10) = (11,2,3); end as given.
    # Z-up metres: (x, y, z) -> (x, -z, y) / 100.
    to_world = lambda p: np.array([p[0], -p[2], p[1]]) / 100
    assert np.allclose(pos[0], to_world((1, 2, 3)))
    assert np.allclose(pos[1], to_world((11, 2, 3)))
    assert np.allclose(pos[2], to_world(end_file))


@pytest.mark.parametrize("order", ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"])
def test_every_rotation_order_against_matrices(order):
    rng = np.random.default_rng(7)
    angles = rng.uniform(-170, 170, size=(5, 3))
    lines = [" ".join(f"{v:.6f}" for v in [0, 0, 0, 0, 0, 0, *a]) for a in angles]  # root at rest
    text = chain_text(order, "0 0 0", frames=5).rsplit("Frame Time: 0.01\n", 1)[0]
    text += "Frame Time: 0.01\n" + "\n".join(lines) + "\n"
    motion = bvh.parse_bvh_text(text, units="cm", up="y")
    r = np.tile(np.eye(3), (5, 1, 1))
    for k, axis in enumerate(order):
        r = r @ axis_matrix(axis, angles[:, k])
    end_file = np.array([0, 0, 10.0]) + r @ np.array([0, 0, 10.0])
    assert np.allclose(motion.joint_positions()[:, 2], end_file / 100 @ C.T, atol=1e-12)


HUMAN = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 20 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT Head
    {
      OFFSET 0 50 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      End Site
      {
        OFFSET 0 20 0
      }
    }
  }
  JOINT LeftUpLeg
  {
    OFFSET 10 -5 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT LeftLeg
    {
      OFFSET 0 -45 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT LeftFoot
      {
        OFFSET 0 -42 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        End Site
        {
          OFFSET 0 -8 12
        }
      }
    }
  }
  JOINT RightUpLeg
  {
    OFFSET -10 -5 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT RightLeg
    {
      OFFSET 0 -45 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT RightFoot
      {
        OFFSET 0 -42 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        End Site
        {
          OFFSET 0 -8 12
        }
      }
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.0333333
"""
HUMAN_FRAMES = [
    "5 100 -3 10 5 -20 3 2 1 -4 6 2 10 -30 5 40 2 1 -15 3 2 -12 25 -3 5 1 -2 2 -1 3",
    "6 100 -1 12 4 -22 2 2 2 -3 5 1 12 -28 4 38 1 2 -14 2 1 -10 24 -2 6 2 -1 3 -2 2",
    "7 99 1 14 3 -24 1 3 2 -2 4 0 14 -26 3 36 0 3 -13 1 0 -8 23 -1 7 3 0 4 -3 1",
]


def human(frames=HUMAN_FRAMES, head=HUMAN, newline="\n") -> str:
    return (head + "\n".join(frames) + "\n").replace("\n", newline)


def test_human_text_detects_cm_and_y_up():
    result = bvh.convert_bvh(bvh.parse_bvh(human()))
    assert (result.units, result.up) == ("cm", "y")
    assert result.motion.fps == 30.0
    assert result.motion.skeleton.names[-1] == "RightFoot_End"


def test_crlf_and_tabs_read_the_same():
    ref = bvh.parse_bvh_text(human())
    tabbed = human().replace("  ", "\t").replace(" ", "\t")
    for text in (human(newline="\r\n"), tabbed, human(newline="\r")):
        other = bvh.parse_bvh_text(text)
        assert other.skeleton.names == ref.skeleton.names
        assert np.array_equal(other.joint_positions(), ref.joint_positions())


def y_up_to_z_up_text(text: str) -> str:
    """Rewrite a Y-up BVH as Z-up: offsets and position channels (x, y, z) -> (x, -z, y),
    rotation channels renamed accordingly (Y -> Z, Z -> -Y: angles negated)."""
    def offset(m):
        x, y, z = (float(v) for v in m.group(1).split())
        return f"OFFSET {x:g} {-z:g} {y:g}"

    text = re.sub(r"OFFSET ([-\d. ]+)", offset, text)
    text = text.replace("Yposition", "TMP").replace("Zposition", "Yposition").replace("TMP", "Zposition")
    text = text.replace("Yrotation", "TMP").replace("Zrotation", "Yrotation").replace("TMP", "Zrotation")
    return text


def test_z_up_file_is_detected_and_matches_y_up():
    # channels per joint after the rename: root Xp Zp Yp Yr Xr Zr, joints Yr Xr Zr; file values
    # for the new Z position (old Y) stay, new Y position = -(old Z), new Yrotation = -(old Z).
    frames = []
    for line in HUMAN_FRAMES:
        v = np.array(line.split(), dtype=float)
        v[2] = -v[2]  # Zposition column now holds file Y; old Z position -> new -Y
        rot = v[3:].reshape(-1, 3)
        rot[:, 0] = -rot[:, 0]  # old Zrotation is now Yrotation about -Y
        frames.append(" ".join(f"{x:g}" for x in v))
    text = y_up_to_z_up_text(HUMAN)
    z_up = bvh.convert_bvh(bvh.parse_bvh(human(frames, head=text)))
    y_up = bvh.convert_bvh(bvh.parse_bvh(human()))
    assert z_up.up == "z" and y_up.up == "y"
    assert np.allclose(z_up.motion.joint_positions(), y_up.motion.joint_positions(), atol=1e-12)


def test_explicit_up_and_units_override():
    auto = bvh.parse_bvh_text(human())
    metres = bvh.parse_bvh_text(human(), units="m", up="y")
    assert np.allclose(metres.joint_positions(), auto.joint_positions() * 100)
    custom = bvh.parse_bvh_text(human(), units=0.02)
    assert np.allclose(custom.joint_positions(), auto.joint_positions() * 2)
    forced_z = bvh.parse_bvh_text(human(), up="z")
    assert not np.allclose(forced_z.joint_positions(), auto.joint_positions())
    with pytest.raises(ConfigError, match="unknown units"):
        bvh.parse_bvh_text(human(), units="furlong")
    with pytest.raises(ConfigError, match="up must be"):
        bvh.parse_bvh_text(human(), up="x")


def test_detect_units_rule():
    assert bvh.detect_units(1.75) == "m"
    assert bvh.detect_units(168.0) == "cm"
    assert bvh.detect_units(1690.0) == "mm"
    assert bvh.detect_units(66.0) == "inch"
    assert bvh.detect_units(30.0) == "cmu"


def scaled_human(factor: float) -> str:
    """HUMAN with every length (OFFSETs, root positions) multiplied by ``factor``."""
    def offset(m):
        return "OFFSET " + " ".join(f"{float(v) * factor:.9g}" for v in m.group(1).split())

    head = re.sub(r"OFFSET ([-\d. ]+)", offset, HUMAN)
    frames = []
    for line in HUMAN_FRAMES:
        v = line.split()
        frames.append(" ".join([f"{float(x) * factor:.9g}" for x in v[:3]] + v[3:]))
    return human(frames, head=head)


@pytest.mark.parametrize("units, factor", [("m", 0.01), ("cm", 1.0), ("mm", 10.0), ("inch", 1 / 2.54),
                                           ("cmu", 0.45 / 2.54)])
def test_units_are_detected_from_the_body_height(units, factor):
    result = bvh.convert_bvh(bvh.parse_bvh(scaled_human(factor)))
    assert result.units == units
    assert np.allclose(result.motion.joint_positions(), bvh.parse_bvh_text(human()).joint_positions())


def test_single_axis_rotation_channel():
    text = chain_text("Z", "90").replace("1 2 3 0 0 90 90", "0 0 0 0 0 0 90")
    motion = bvh.parse_bvh_text(text, units="cm", up="y")
    # Rz(90) leaves (0, 0, 10) where it is: the end site is 20 cm along file +Z
    assert np.allclose(motion.joint_positions()[0, 2], np.array([0, 0, 20.0]) / 100 @ C.T)
    text = chain_text("X", "90").replace("1 2 3 0 0 90 90", "0 0 0 0 0 0 90")
    motion = bvh.parse_bvh_text(text, units="cm", up="y")
    # Rx(90) (0, 0, 10) = (0, -10, 0)
    assert np.allclose(motion.joint_positions()[0, 2], np.array([0, -10, 10.0]) / 100 @ C.T)


def test_name_table_option():
    from synthcap.motion.joint_sets import NameTableError

    assert bvh.convert_bvh(bvh.parse_bvh(human())).rig is None  # joint-name heuristics
    with pytest.raises(NameTableError, match="does not fit"):
        bvh.parse_bvh_text(human(), name_table="cmu_bvh")
    with pytest.raises(ConfigError, match="unknown name table"):
        bvh.parse_bvh_text(human(), name_table="no_such_rig")
    with pytest.raises(ConfigError, match="skip_frames"):
        bvh.parse_bvh_text(human(), skip_frames=3)


def six_channel_text(spine_values: list[str]) -> tuple[str, list[str]]:
    """HUMAN with position channels on Spine (its three values given per frame)."""
    head = HUMAN.replace(
        "OFFSET 0 20 0\n    CHANNELS 3 Zrotation Xrotation Yrotation",
        "OFFSET 0 20 0\n    CHANNELS 6 Zrotation Xposition Xrotation Yposition Zposition Yrotation",
    )
    frames = []
    for line, (x, y, z) in zip(HUMAN_FRAMES, spine_values):
        v = line.split()
        frames.append(" ".join(v[:6] + [v[6], x, v[7], y, z, v[8]] + v[9:]))
    return head, frames


def test_position_channels_on_a_non_root_joint_replace_offset():
    head, frames = six_channel_text([("0", "20", "0"), ("0", "20.00001", "0"), ("0", "19.99999", "0")])
    result = bvh.convert_bvh(bvh.parse_bvh(human(frames, head=head)))
    assert result.position_channels == "replace"
    ref = bvh.parse_bvh_text(human())
    assert np.allclose(result.motion.joint_positions(), ref.joint_positions(), atol=1e-6)


def test_position_channels_near_zero_are_added_to_offset():
    head, frames = six_channel_text([("0", "0", "0")] * 3)
    result = bvh.convert_bvh(bvh.parse_bvh(human(frames, head=head)))
    assert result.position_channels == "add"
    assert np.allclose(result.motion.joint_positions(), bvh.parse_bvh_text(human()).joint_positions())


def test_moving_non_root_joint_is_refused_unless_tolerated(tmp_path):
    head, frames = six_channel_text([("0", "20", "0"), ("0", "25", "0"), ("0", "20", "0")])
    path = tmp_path / "stretch.bvh"
    path.write_text(human(frames, head=head))
    with pytest.raises(MotionFormatError, match="'Spine' has position channels that move it 50.0 mm") as err:
        bvh.load_bvh(path)
    assert str(err.value).startswith(f"{path}:6:")  # the Spine declaration
    motion = bvh.load_bvh(path, translation_tolerance=0.06)
    spine = motion.skeleton.index("Spine")
    assert np.allclose(motion.skeleton.offsets[spine], [0, 0, 0.2])  # median folded, Z up


def test_placeholder_root_is_merged_exactly():
    wrapped = HUMAN.replace("ROOT Hips\n{\n  OFFSET 0 0 0\n", "ROOT Ref\n{\n  OFFSET 0 0 0\n  CHANNELS 6 "
                            "Xposition Yposition Zposition Zrotation Xrotation Yrotation\n  JOINT Hips\n  {\n"
                            "  OFFSET 0 0 0\n", 1).replace("}\nMOTION", "}\n}\nMOTION")
    ref_values = ["0 0 50 0 30 0", "0 0 60 0 35 0", "0 0 70 0 40 0"]
    frames = [r + " " + f for r, f in zip(ref_values, HUMAN_FRAMES)]
    raw = bvh.parse_bvh(human(frames, head=wrapped))
    result = bvh.convert_bvh(raw)
    assert result.merged_root == "Ref" and result.motion.skeleton.names[0] == "Hips"
    want = reference_positions(raw, result.scale)[:, 1:]
    assert np.allclose(result.motion.joint_positions(), want, atol=1e-12)


@pytest.mark.skipif(not MOCAP.exists(), reason="shared mocap folder missing")
def test_skip_frames_drops_cmu_tpose():
    full = bvh.load_bvh(MOCAP / "cmu_02_03.bvh", skip_frames=0)
    trimmed = bvh.load_bvh(MOCAP / "cmu_02_03.bvh")  # skip_frames=None: the T-pose frame found and dropped
    assert trimmed.num_frames == bvh.load_bvh(MOCAP / "cmu_02_03.bvh", skip_frames=bvh.CMU_TPOSE_FRAMES).num_frames
    assert trimmed.num_frames == full.num_frames - 1
    assert np.allclose(trimmed.rotations, full.rotations[1:])
    assert np.allclose(trimmed.root_positions, full.root_positions[1:])


# ----------------------------------------------------------------------------- bad input

def swap(old: str, new: str):
    return lambda text: text.replace(old, new, 1)


ZXY = "CHANNELS 3 Zrotation Xrotation Yrotation"
BAD_CASES = {
    # name: (transform of the good text, expected line, words in the message)
    "truncated": (lambda t: t.rsplit("\n", 2)[0] + "\n", 64, "truncated motion"),
    "wrong_count": (swap(HUMAN_FRAMES[1], HUMAN_FRAMES[1] + " 4"), 63, "has 31 values; expected 30"),
    "unknown_channel": (swap(ZXY, "CHANNELS 3 Zrotation Wrotation Yrotation"), 9, "unknown channel 'Wrotation'"),
    "repeated_axis": (swap(ZXY, "CHANNELS 3 Xrotation Xrotation Yrotation"), 9, "rotation order 'XXY'"),
    "non_numeric": (swap(" 14 -26 3 36 ", " 14 -26 3 abc "), 64, "'abc'"),
    "nan": (swap(" -30 5 40 ", " -30 5 nan "), 62, "expected a finite number"),
    "missing_motion": (lambda t: t.split("MOTION")[0], 58, "no 'MOTION' section"),
    "missing_hierarchy": (swap("HIERARCHY\n", ""), 1, "expected 'HIERARCHY'"),
    "extra_close_brace": (swap("}\nMOTION", "}\n}\nMOTION"), 59, "'}' closes no open joint"),
    "missing_close_brace": (swap("}\nMOTION", "MOTION"), 58, "unbalanced braces"),
    "bad_offset": (swap("OFFSET 0 -45 0", "OFFSET 0 -45"), 26, "expected 'OFFSET x y z'"),
    "bad_frame_count": (swap("Frames: 3", "Frames: three"), 60, "positive whole number of frames"),
    "extra_frames": (lambda t: t + HUMAN_FRAMES[0] + "\n", 65, "more frame lines"),
    "end_site_channels": (swap("OFFSET 0 20 0\n      }", "OFFSET 0 20 0\n      CHANNELS 1 Xrotation\n      }"), 17,
                          "an End Site has no CHANNELS"),
    "second_root": (swap("}\nMOTION", "}\nROOT Other\nMOTION"), 59, "a second ROOT"),
    "no_frame_time": (swap("Frame Time: 0.0333333", "FrameTime 0.03"), 61, "expected 'Frame Time:"),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_input_names_file_and_line(tmp_path, case):
    transform, line, words = BAD_CASES[case]
    path = tmp_path / f"{case}.bvh"
    path.write_text(transform(human()))
    with pytest.raises(MotionFormatError) as err:
        bvh.load_bvh(path)
    message = str(err.value)
    assert message.startswith(f"{path}:{line}: "), message
    assert words in message, message


def test_good_text_line_numbers_used_above():
    lines = human().splitlines()
    assert lines[58] == "MOTION" and lines[61] == HUMAN_FRAMES[0]
