"""Trust flags (issue 17, item 3) on takes the project generates: a sensor's samples lost by
the dropout mechanism flag the joints the lost sensor moves in the solved pose, and nothing
on clean frames; the solve-imu files carry the flags; evaluate reports the MPJPE on trusted
joint-frames and the coverage beside the plain figures; the env's info flags the observed
frame; the prediction pipeline's IMU-LSTM flags its look-back; the hull-support rule of the
vision rows on real mattes."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from synthcap.cli import main as synthcap_main  # noqa: E402
from synthcap.data.hdf5_take import read_take, write_take  # noqa: E402
from synthcap.data.sample import Take, joint_indices  # noqa: E402
from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer  # noqa: E402
from synthcap.envs.mocap_replay import MocapReplayEnv  # noqa: E402
from synthcap.eval.evaluate import EvalConfig, evaluate_folder, load_trusted_predictions  # noqa: E402
from synthcap.imu.config import DropoutConfig  # noqa: E402
from synthcap.imu.dropouts import apply_mask, validity_mask  # noqa: E402
from synthcap.models.config import stage_config_from_dict  # noqa: E402
from synthcap.motion.joint_sets import IMU_NAMES, TC17, TC21  # noqa: E402
from synthcap.predict import IMU_LSTM, PVH, PosePipeline, write_predictions  # noqa: E402
from synthcap.solve.pose_prior import save_prior  # noqa: E402
from synthcap.solve.take_solve import (  # noqa: E402
    TakeSolveConfig, TakeSolveStream, fit_take_prior, performer, solve_take_trusted,
)
from synthcap.training import checkpoint_path, run_stage  # noqa: E402
from synthcap.validity import JointTrust, over_lookback, trust_keys  # noqa: E402
from synthcap.vision.frame_hull import FrameHull  # noqa: E402
from synthcap.vision.hull_support import (  # noqa: E402
    SUPPORT_THRESHOLD, hull_support, point_hull, views_with_foreground, vision_trust,
)

SMALL = dict(rig="human36m", width=40, height_px=32, detector="none", occlusion="labels")
FRAMES = 90
LOST = slice(40, 70)  # half a second of one sensor's samples
ORIENTATION = TakeSolveConfig(method="orientation")
FULL = TakeSolveConfig()

# The TC21 joints a sensor's orientation moves (root-relative): the far end of its bone and
# everything below it along the kinematic chain, the spine and the neck bent evenly between
# the pelvis / sternum / head sensors; the feet are leaves. Written out here from the skeleton,
# not computed by the code under test.
_ARM = {"R": ("RightForeArm", "RightHand"), "L": ("LeftForeArm", "LeftHand")}
_LEG = {"R": ("RightLeg", "RightFoot"), "L": ("LeftLeg", "LeftFoot")}
_UPPER = ("Spine1", "Spine2", "Spine3", "Neck", "Head", "RightShoulder", "LeftShoulder", "RightArm", "LeftArm",
          *_ARM["R"], *_ARM["L"])
DRIVEN = {
    "Head": ("Head",), "Sternum": _UPPER, "Pelvis": tuple(j for j in TC21 if j != "Hips"),
    "L_UpArm": _ARM["L"], "R_UpArm": _ARM["R"], "L_LowArm": ("LeftHand",), "R_LowArm": ("RightHand",),
    "L_UpLeg": _LEG["L"], "R_UpLeg": _LEG["R"], "L_LowLeg": ("LeftFoot",), "R_LowLeg": ("RightFoot",),
    "L_Foot": (), "R_Foot": (),
}

# The joint at the near end of each sensor's bone: moved too where the pose prior shares a lost
# bone's rotation with the sensorless joints above it.
OWN = dict(zip(IMU_NAMES, ("Head", "Spine3", "Hips", "LeftArm", "RightArm", "LeftForeArm", "RightForeArm",
                           "LeftUpLeg", "RightUpLeg", "LeftLeg", "RightLeg", "LeftFoot", "RightFoot")))


def _driven(sensors: np.ndarray) -> np.ndarray:
    """``(K, 13)`` lost samples -> ``(K, 21)`` joints a lost sensor drives (:data:`DRIVEN`)."""
    table = np.array([[name in DRIVEN[s] for name in TC21] for s in IMU_NAMES])  # (13, 21)
    return (np.asarray(sensors, bool)[:, :, None] & table[None]).any(1)


def _unusable(valid: np.ndarray, calibration) -> np.ndarray:
    """``(K, 13)`` samples a solve cannot use: lost, or of a sensor whose T-pose calibration
    was lost (NaN)."""
    calibrated = np.isfinite(np.asarray(calibration["ref"] if isinstance(calibration, dict) else calibration.ref)).all(-1)
    calibrated &= np.isfinite(np.asarray(calibration["bone"] if isinstance(calibration, dict) else calibration.bone)).all(-1)
    return ~np.asarray(valid, bool) | ~calibrated


def _write(path: Path, spec: TakeSpec) -> Path:
    with TakeSynthesizer(spec) as synth:
        write_take(path, synth)
    return path


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("validity")
    _write(root / "random.h5", TakeSpec("random", "procedural:random?seconds=3&seed=5", 4, imu_preset="ideal",
                                        frames=(0, FRAMES), **SMALL))
    return root


@pytest.fixture(scope="module")
def take(folder) -> Take:
    return read_take(folder / "random.h5")


def _lose(take: Take, lost: np.ndarray) -> Take:
    """The take with the samples ``lost (T, 13)`` dropped by the dropout mechanism."""
    valid = np.asarray(take.imu_valid, bool) & ~lost
    readings = {f: apply_mask(getattr(take, f), valid) for f in ("imu_orientation", "imu_acceleration", "imu_gyro")}
    return dataclasses.replace(take, imu_valid=valid, **readings)


def _one_sensor(take: Take, sensor: int, frames: slice = LOST) -> np.ndarray:
    lost = np.zeros((take.num_frames, len(IMU_NAMES)), bool)
    lost[frames, sensor] = True
    return lost


def _moved_mm(take: Take, lost: np.ndarray, config: TakeSolveConfig, clean: np.ndarray) -> tuple[np.ndarray, JointTrust]:
    joints, trust = solve_take_trusted(_lose(take, lost), config)
    return np.linalg.norm(joints - clean, axis=-1) * 1000.0, trust


# ---------------------------------------------------------------------------- (a) the solves
def test_a_clean_take_is_trusted_everywhere(take):
    for config in (ORIENTATION, FULL):
        _, trust = solve_take_trusted(take, config)
        assert trust.valid.shape == (FRAMES, len(TC21)) and trust.valid.all()
        assert (trust.confidence == 1.0).all()


@pytest.mark.parametrize("sensor", IMU_NAMES)
def test_a_lost_sensor_flags_the_joints_it_drives_and_no_other(take, sensor):
    """Orientation-only solve: the flagged joints are those of :data:`DRIVEN`, exactly the
    ones whose solved position the loss changes, in the lost frames only."""
    s = IMU_NAMES.index(sensor)
    clean, _ = solve_take_trusted(take, ORIENTATION)
    moved, trust = _moved_mm(take, _one_sensor(take, s), ORIENTATION, clean)
    expected = np.array([name in DRIVEN[sensor] for name in TC21])
    assert (~trust.valid[LOST] == expected).all()
    assert trust.valid[: LOST.start].all() and trust.valid[LOST.stop :].all()
    assert (trust.confidence[LOST][:, expected] < 1).all() and (trust.confidence[~_driven(_one_sensor(take, s))] == 1).all()
    # against the solver: what the loss moves (> 0.5 mm somewhere in the lost frames) is what is flagged
    assert np.array_equal(moved[LOST].max(0) > 0.5, expected), TC21
    assert moved[~_driven(_one_sensor(take, s))].max() < 1e-6


def test_a_bursts_from_the_dropout_model_flag_what_they_move(take):
    """Bursts of lost samples (the simulator's dropout model, all sensors): per frame, every
    joint the loss moves is flagged and the flags are those of the lost sensors."""
    arrived = validity_mask(FRAMES, len(IMU_NAMES), 60.0, DropoutConfig(burst_rate_per_min=20.0, burst_mean_s=0.3),
                            np.random.default_rng(3))
    lost = ~arrived
    assert 0.05 < lost.mean() < 0.5 and lost.any(1).sum() < FRAMES  # some clean frames too
    clean, _ = solve_take_trusted(take, ORIENTATION)
    moved, trust = _moved_mm(take, lost, ORIENTATION, clean)
    assert np.array_equal(~trust.valid, _driven(lost))
    assert (moved[trust.valid] < 1e-6).all()
    assert trust.valid[~lost.any(1)].all()


@pytest.fixture(scope="module")
def prior(folder, take) -> TakeSolveConfig:
    path = folder / "prior.npz"
    save_prior(fit_take_prior([folder / "random.h5"]), path)
    return TakeSolveConfig(prior=str(path))


@pytest.mark.parametrize("sensor", ["R_UpArm", "R_LowArm", "Sternum", "L_LowLeg", "R_Foot"])
@pytest.mark.parametrize("with_prior", [False, True])
def test_a_full_solve_flags_every_joint_the_loss_moves(take, prior, sensor, with_prior):
    """The full energy solve (acceleration term, optionally the pose prior): every joint the
    loss moves by more than 5 mm is flagged in that frame, the frames after the sensor came
    back included (the acceleration term holds the two frames before at their solution)."""
    config = prior if with_prior else FULL
    s = IMU_NAMES.index(sensor)
    clean, _ = solve_take_trusted(take, config)
    moved, trust = _moved_mm(take, _one_sensor(take, s), config, clean)
    untrusted_moves = np.where(trust.valid, moved, 0.0)
    t, j = np.unravel_index(untrusted_moves.argmax(), moved.shape)
    assert untrusted_moves.max() < 5.0, f"{TC21[j]} moved {untrusted_moves.max():.1f} mm at frame {t}, trusted"
    expected = _driven(_one_sensor(take, s))[LOST]
    if with_prior:
        expected[:, TC21.index(OWN[sensor])] = True
    assert np.array_equal(~trust.valid[LOST], expected)  # while the sensor is out: its joints only
    assert trust.valid[LOST.stop + 8 :].all() and trust.valid[: LOST.start].all()


def test_a_full_solve_of_a_sensor_lost_all_take_flags_its_joints_only(take):
    lost = _one_sensor(take, IMU_NAMES.index("R_LowArm"), slice(None))
    clean, _ = solve_take_trusted(take, FULL)
    moved, trust = _moved_mm(take, lost, FULL, clean)
    assert np.array_equal(~trust.valid, _driven(lost))
    assert moved[trust.valid].max() < 5.0 and moved[~trust.valid].max() > 50.0


def test_a_streamed_solve_gives_the_flags_of_the_whole_take(take):
    lost = _one_sensor(take, IMU_NAMES.index("R_UpArm"))
    lost[10:12, IMU_NAMES.index("L_LowLeg")] = True
    damaged = _lose(take, lost)
    for config in (ORIENTATION, FULL):
        whole = solve_take_trusted(damaged, config)[1]
        stream = TakeSolveStream(damaged.info, performer(damaged), config)
        parts = []
        for start in range(0, FRAMES, 7):
            chunk = slice(start, start + 7)
            stream.push(damaged.imu_orientation[chunk], damaged.imu_acceleration[chunk], damaged.imu_valid[chunk])
            parts.append(stream.trust(damaged.imu_orientation[chunk], damaged.imu_valid[chunk]))
        assert np.array_equal(np.concatenate([p.valid for p in parts]), whole.valid)
        assert np.array_equal(np.concatenate([p.confidence for p in parts]), whole.confidence)


# ---------------------------------------------------------------------------- (b) solve-imu files
def test_b_solve_imu_files_carry_the_flags_of_generated_dropouts(tmp_path):
    """A take generated with the IMU simulator's dropouts (an IMU preset file): ``synthcap
    solve-imu`` writes ``valid`` / ``confidence`` that flag the driven joints where samples
    were lost, and reading the file back gives the flags of the solve."""
    preset = tmp_path / "dropping.toml"
    preset.write_text(Path("sim_assets/imu/ideal.toml").read_text().replace('name = "ideal"', 'name = "dropping"')
                      + "\n[dropouts]\nburst_rate_per_min = 8.0\nburst_mean_s = 0.2\n")
    path = _write(tmp_path / "takes" / "drops.h5", TakeSpec("drops", "procedural:walk?seconds=3", 9, imu_preset=str(preset),
                                                            frames=(0, 90), **SMALL))
    take = read_take(path)
    lost = _unusable(take.imu_valid, take.info.imu_calibration)
    assert (~np.asarray(take.imu_valid)).any() and lost.any(1).sum() < 90
    assert synthcap_main(["solve-imu", str(path), "--out", str(tmp_path / "solved"), "--method", "orientation"]) == 0
    with np.load(tmp_path / "solved" / "drops.npz") as z:
        assert {"joints", "valid", "confidence"} <= set(z.files)
        valid, confidence = z["valid"], z["confidence"]
    assert valid.dtype == bool and valid.shape == (90, len(TC21)) and confidence.dtype == np.float32
    assert np.array_equal(~valid, _driven(lost))
    expected = solve_take_trusted(take, ORIENTATION)[1]
    assert np.array_equal(valid, expected.valid) and np.array_equal(confidence, expected.confidence)


def test_b_a_solved_file_without_flags_is_redone(take, folder, tmp_path):
    """A solved file of an older version (joints and config, no flags) is not kept."""
    out = tmp_path / "solved"
    assert synthcap_main(["solve-imu", str(folder / "random.h5"), "--out", str(out), "--method", "orientation"]) == 0
    with np.load(out / "random.npz") as z:
        old = {k: z[k] for k in ("joints", "method", "config")}
    np.savez(out / "random.npz", **old)
    assert synthcap_main(["solve-imu", str(folder / "random.h5"), "--out", str(out), "--method", "orientation"]) == 0
    with np.load(out / "random.npz") as z:
        assert z["valid"].all() and z["valid"].shape == (FRAMES, len(TC21))


# ---------------------------------------------------------------------------- (c) evaluate
def test_c_evaluate_reports_trusted_mpjpe_and_coverage(take, folder, tmp_path):
    """Predictions built from the truth: 20 mm off everywhere on the left hand, 400 mm off on
    the flagged right hand in frames 10-39 and the root flagged in frame 80 (a frame whose
    root-relative errors rest on an untrusted root is not trusted)."""
    tc17 = joint_indices("tc17")
    truth = np.asarray(take.joints, np.float64)[:, tc17]                 # (T, 17, 3) world
    pred = truth.copy()
    hand, left, root = TC17.index("RightHand"), TC17.index("LeftHand"), TC17.index("Hips")
    pred[:, left, 0] += 0.02
    pred[10:40, hand, 2] += 0.4
    valid = np.ones((FRAMES, len(TC17)), bool)
    valid[10:40, hand] = False
    valid[80, root] = False
    confidence = valid.astype(np.float32)
    path = write_predictions(tmp_path / "pred.npz", {"random": pred}, {"random": JointTrust(valid, confidence)})
    read, trust = load_trusted_predictions(path, take, "tc17")
    assert np.array_equal(trust.valid, valid) and np.allclose(read, pred)

    out = tmp_path / "eval"
    evaluate_folder(folder, out, EvalConfig(tri_cpm=False, predictions={"m": path}, overlay_frames=()))
    error = np.zeros((FRAMES, len(TC17)))
    error[:, left] = 20.0
    error[10:40, hand] = 400.0
    trusted = valid & valid[:, root : root + 1]
    summary = json.loads((out / "summary.json").read_text())["m/random"]
    assert summary["mpjpe_mm"] == pytest.approx(error.mean(), abs=1e-3)
    assert summary["mpjpe_trusted_mm"] == pytest.approx(error[trusted].mean(), abs=1e-3)
    assert summary["mpjpe_flagged_mm"] == pytest.approx(error[~trusted].mean(), abs=1e-3)
    assert summary["trusted_share"] == pytest.approx(trusted.mean(), abs=1e-9)
    assert summary["trusted_share"] == pytest.approx(1 - (30 + 17) / (FRAMES * 17), abs=1e-9)
    assert summary["coverage"] == pytest.approx(1.0)  # every joint estimated
    table = (out / "table.md").read_text()
    assert "MPJPE on trusted joint-frames" in table and "Coverage (% of joint-frames trusted)" in table
    assert f"{100 * trusted.mean():.1f}" in (out / "coverage.csv").read_text()
    assert f"{error[trusted].mean():.1f}" in (out / "trusted_table.csv").read_text()
    rows = (out / "per_take.csv").read_text().splitlines()
    head, line = rows[0].split(","), rows[1].split(",")
    assert float(line[head.index("mpjpe_trusted_mm")]) == pytest.approx(error[trusted].mean(), abs=0.05)
    assert float(line[head.index("trusted_share")]) == pytest.approx(trusted.mean(), abs=5e-4)
    with np.load(out / "predictions" / "m.npz") as z:  # evaluate's own copy keeps the flags
        assert np.array_equal(z[trust_keys("random")[0]], valid)


def test_c_a_predictions_file_without_flags_is_trusted_where_estimated(take, folder, tmp_path):
    truth = np.asarray(take.joints, np.float64)[:, joint_indices("tc17")]
    pred = truth.copy()
    pred[5:15, TC17.index("LeftFoot")] = np.nan  # not estimated
    path = write_predictions(tmp_path / "plain.npz", {"random": pred})
    _, trust = load_trusted_predictions(path, take, "tc17")
    assert (~trust.valid).sum() == 10 and not trust.valid[5:15, TC17.index("LeftFoot")].any()
    evaluate_folder(folder, tmp_path / "eval", EvalConfig(tri_cpm=False, predictions={"m": path}, overlay_frames=()))
    summary = json.loads((tmp_path / "eval" / "summary.json").read_text())["m/random"]
    assert summary["trusted_share"] == pytest.approx(1.0)
    assert summary["coverage"] == pytest.approx(1 - 10 / (FRAMES * 17))
    assert summary["mpjpe_flagged_mm"] is None and summary["mpjpe_trusted_mm"] == pytest.approx(0.0, abs=1e-6)


# ---------------------------------------------------------------------------- (d) the env
def test_d_env_info_flags_the_joints_of_lost_sensors_in_the_observed_frame(tmp_path):
    preset = tmp_path / "dropping.toml"
    preset.write_text(Path("sim_assets/imu/ideal.toml").read_text().replace('name = "ideal"', 'name = "dropping"')
                      + "\n[dropouts]\nburst_rate_per_min = 12.0\nburst_mean_s = 0.15\n")
    env = MocapReplayEnv(motions=("procedural:walk?seconds=3&seed=0",), imu_presets=(str(preset),), width=64, height=36)
    tc17 = joint_indices("tc17")
    try:
        obs, info = env.reset(seed=1)
        seen_loss = seen_clean = 0
        for _ in range(90):
            lost = _unusable(obs["imu_valid"].astype(bool), info["imu_calibration"])
            assert np.array_equal(~info["imu_joints_valid"], _driven(lost[None])[0, tc17])
            assert info["imu_joints_valid"].shape == (17,) and info["imu_joints_valid"].dtype == bool
            assert info["views_valid"].all()  # clean mattes
            in_hull, _ = point_hull(obs["mattes"], info["cameras"], info["joints_world_tc17"])
            assert np.array_equal(info["vision_joints_valid"], in_hull) and in_hull.sum() >= 12  # 64 x 36: thin hands
            seen_loss += bool((~info["imu_joints_valid"]).any())
            seen_clean += bool(info["imu_joints_valid"].all())
            obs, _, done, _, info = env.step(info["joints_tc17"].astype(np.float32))
            if done:
                break
        assert seen_loss and seen_clean
    finally:
        env.close()


def test_d_a_blank_view_empties_the_hull_at_every_joint():
    """point_hull (the env's vision flags) on a generated frame: every true joint is inside
    the hull of the mattes; with one view's matte blanked none is."""
    with TakeSynthesizer(TakeSpec("hull", "procedural:walk?seconds=3", 2, rig="human36m", width=96, height_px=72,
                                  detector="none", occlusion="labels", frames=(0, 3))) as synth:
        sample = synth.sample(1)
        joints = sample.joint_set("tc17")
        inside, views = point_hull(sample.mattes, sample.take.cameras, joints)
        assert inside.all() and (views >= 2).all()
        blank = np.array(sample.mattes, np.float32)
        blank[2] = 0.0
        inside, _ = point_hull(blank, sample.take.cameras, joints)
        assert not inside.any()


# ---------------------------------------------------------------------------- (e) predictions
def test_e_hull_support_of_true_joints_and_of_a_missing_view():
    """The vision rows' rule on real mattes (a generated take, the project's PVH): the true
    root-relative joints are supported (>= the threshold) in a clean volume, nowhere once one
    view is blank (the product over the views is empty), and a joint placed a metre away is not."""
    spec = TakeSpec("pvh", "procedural:walk?seconds=3", 3, rig="human36m", width=160, height_px=120, detector="none",
                    occlusion="labels", frames=(0, 4), faults="clean")
    with TakeSynthesizer(spec) as synth:
        samples = [synth.sample(t) for t in range(0, 4, 2)]
        hull = FrameHull(samples[0].take.cameras)
        volumes, blanks, joints, views, blank_views = [], [], [], [], []
        for s in samples:
            volumes.append(hull(s.mattes, None)[0][0])
            mattes = np.array(s.mattes, np.float32)
            mattes[1] = 0.0
            blanks.append(hull(mattes, None)[0][0])
            joints.append(s.joint_set("tc17", root_relative=True))
            views.append(views_with_foreground(s.mattes))
            blank_views.append(views_with_foreground(mattes))
    joints = np.stack(joints)
    support = hull_support(np.stack([v.numpy() for v in volumes]), joints, views=np.stack(views))
    assert support.shape == (2, 17) and (support >= SUPPORT_THRESHOLD).all(), support.min()
    assert vision_trust(support).valid.all()
    blank = np.stack([v.numpy() for v in blanks])
    assert blank.sum() > 0  # the views abstain where they do not see: the volume keeps some occupancy
    assert (hull_support(blank, joints, views=np.stack(blank_views)) == 0).all()
    far = joints.copy()
    far[:, TC17.index("RightHand")] += np.array([1.0, 0.0, 0.0])
    trust = vision_trust(hull_support(np.stack([v.numpy() for v in volumes]), far))
    assert not trust.valid[:, TC17.index("RightHand")].any()


def test_e_lookback_rule_is_the_window_minimum():
    valid = np.ones((12, 2), bool)
    valid[3, 0] = False
    conf = np.ones((12, 2), np.float32)
    conf[3, 0], conf[6, 1] = 0.0, 0.25
    out = over_lookback(JointTrust(valid, conf), 4)
    assert np.array_equal(np.nonzero(~out.valid[:, 0])[0], [3, 4, 5, 6]) and out.valid[:, 1].all()
    assert np.allclose(out.confidence[6:10, 1], 0.25) and out.confidence[10, 1] == 1.0


@pytest.mark.usefixtures("one_torch_thread")
def test_e_imu_lstm_row_flags_its_lookback_after_a_loss(take, folder, tmp_path):
    """A tiny IMU-LSTM (raw orientations) trained here: its predictions are flagged where a
    driving sensor was lost within its look-back window, batched and streamed alike, and the
    infer path writes the flags evaluate reads."""
    table = {"stage": "lstm_imu", "size": "small", "out_dir": str(tmp_path / "lstm"), "seed": 0,
             "data": {"train": str(folder / "random.h5"), "joint_set": "tc17"},
             "model": {"temporal": {"hidden": 16}}, "optim": {"batch_size": 4, "steps": 2},
             "log": {"progress": False, "checkpoint_every": 0}}
    run_stage(stage_config_from_dict(table), resume=False, device="cpu")
    pipeline = PosePipeline.load(checkpoint_path(tmp_path / "lstm"))
    lookback = pipeline.nets.lookback
    s = IMU_NAMES.index("R_LowArm")
    damaged = _lose(take, _one_sensor(take, s))
    joints, trust = pipeline.predict_take_trusted(damaged)
    flags = trust[IMU_LSTM]
    hand = TC17.index("RightHand")
    expected = np.zeros(FRAMES, bool)
    expected[LOST.start : min(FRAMES, LOST.stop + lookback - 1)] = True
    assert np.array_equal(~flags.valid[:, hand], expected)
    others = np.delete(np.arange(17), hand)
    assert flags.valid[:, others].all()
    pipeline.start(damaged)
    streamed = []
    for t in range(FRAMES):
        pipeline.step(damaged.sample(t))
        streamed.append(pipeline.last_trust[IMU_LSTM].valid[0])
    assert np.array_equal(np.stack(streamed), flags.valid)
    path = write_predictions(tmp_path / "lstm.npz", {"random": joints[IMU_LSTM]}, {"random": flags})
    assert np.array_equal(load_trusted_predictions(path, take, "tc17")[1].valid, flags.valid)


@pytest.mark.usefixtures("one_torch_thread")
def test_e_pvh_row_is_untrusted_in_frames_with_a_blank_view(tmp_path):
    """A tiny PVH convnet trained here on a generated take: in frames where one view's matte
    is blank the pipeline (which makes the PVH from the mattes) flags every joint of the PVH
    row, batched and streamed alike."""
    spec = TakeSpec("tiny", "procedural:walk?seconds=3", seed=7, rig="human36m", width=96, height_px=80,
                    frames=(0, 8), pvh=True, occlusion="labels")
    _write(tmp_path / "tiny.h5", spec)
    table = {"stage": "pvh_net", "size": "small", "out_dir": str(tmp_path / "pvh_net"), "seed": 3,
             "model": {"pvh_net": {"conv": [8, 8, 8, 8], "fc": [64, 64]}},
             "data": {"train": str(tmp_path / "tiny.h5")}, "log": {"progress": False, "checkpoint_every": 0},
             "optim": {"batch_size": 4, "steps": 2}}
    run_stage(stage_config_from_dict(table), resume=False, device="cpu")
    pipeline = PosePipeline.load(checkpoint_path(tmp_path / "pvh_net"))
    take = read_take(tmp_path / "tiny.h5")
    mattes = np.array(take.mattes, np.float32)
    mattes[3:6, 1] = 0.0
    take = dataclasses.replace(take, mattes=mattes)
    _, trust = pipeline.predict_take_trusted(take)
    flags = trust[PVH]
    assert not flags.valid[3:6].any() and (flags.confidence[3:6] == 0).all()
    pipeline.start(take)
    streamed = []
    for t in range(take.num_frames):
        pipeline.step(take.sample(t))
        streamed.append(pipeline.last_trust[PVH].valid[0])
    assert np.array_equal(np.stack(streamed), flags.valid)
