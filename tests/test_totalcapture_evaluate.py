"""``synthcap evaluate --dataset totalcapture`` end to end on two synthetic "subjects" (S1 seen,
S4 unseen) that the project exported in TotalCapture's layout, named like the test sequences
(walking2, freestyle3, acting3), and read back through the real-data importer: the paper's
table layout, plots, overlays, predictions; the round trip (the same numbers within 1 mm as
the original synthetic takes with the same checkpoint); Tri-CPM from imported detections."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from synthcap.cameras.model import CameraArray
from synthcap.datasets.totalcapture.export import export_totalcapture, tc21_orientations
from synthcap.data.hdf5_take import open_take, read_pvh, read_take, write_take
from synthcap.data.sample import select_joints
from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer, tc21_positions
from synthcap.datasets.totalcapture.cache import import_totalcapture
from synthcap.datasets.totalcapture.options import TotalCaptureOptions
from synthcap.datasets.totalcapture.reader import read_cameras
from synthcap.errors import ConfigError, InputFormatError
from synthcap.cli.evaluate import add_evaluate_parser
from synthcap.eval.evaluate import EvalConfig, Evaluation, evaluate_take
from synthcap.eval.totalcapture_eval import load_pipeline, predict_takes, tri_cpm_real
from synthcap.models.config import stage_config_from_dict
from synthcap.motion.sources import load_motion
from synthcap.motion.totalcapture_gt import ORI_FILE, POS_FILE, write_totalcapture_gt
from synthcap.training import checkpoint_path, run_stage

FRAMES = 8
# Per subject: the synthetic take behind each exported sequence (export numbers them per word).
ORDER = ("walk", "walk", "random", "random", "random", "acting", "acting", "acting")
TEST_OF = {"walking2": "walk", "freestyle3": "random", "acting3": "acting"}
SUBJECTS = {"S1": ("male", 1), "S4": ("female", 4)}


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _acting_source(folder, seed):
    """A motion whose type is ``acting``: a procedural motion written as TotalCapture ground
    truth in a folder named ``acting`` (motion type = the source's name)."""
    motion = load_motion(f"procedural:random?seconds=2&seed={seed}")
    folder.mkdir(parents=True)
    write_totalcapture_gt((tc21_positions(motion), tc21_orientations(motion)), folder / POS_FILE, folder / ORI_FILE)
    return str(folder)


def _take(folder, name, motion, seed, body):
    spec = TakeSpec(name=name, motion=motion, seed=seed, body=body, width=64, height_px=48, frames=(0, FRAMES),
                    imu_preset="xsens", detector="none", store_rgb=True)
    with TakeSynthesizer(spec) as synth:
        return write_take(folder / f"{name}.h5", synth)


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """Synthetic takes per subject, their TotalCapture export, and a raw IMU-LSTM checkpoint."""
    base = tmp_path_factory.mktemp("tc_eval")
    originals = {}
    for subject, (body, seed) in SUBJECTS.items():
        folder = base / "synthetic" / subject
        folder.mkdir(parents=True)
        motions = {"walk": f"procedural:walk?seconds=3&seed={seed}",
                   "random": f"procedural:random?seconds=3&seed={seed + 1}",
                   "acting": _acting_source(base / "motions" / subject / "acting", seed + 2)}
        originals[subject] = {kind: _take(folder, f"{subject.lower()}_{kind}", m, 10 * seed + i, body)
                              for i, (kind, m) in enumerate(motions.items())}
        export_totalcapture([originals[subject][k] for k in ORDER], base / "tc", subject=subject)
    table = {"stage": "lstm_imu", "size": "small", "out_dir": str(base / "imu"), "seed": 3,
             "model": {"temporal": {"hidden": 16}}, "data": {"train": str(base / "synthetic" / "S1")},
             "optim": {"batch_size": 4, "steps": 6}, "log": {"progress": False, "checkpoint_every": 0}}
    run_stage(stage_config_from_dict(table), resume=False, device="cpu")
    return base, originals, checkpoint_path(base / "imu")


def run(argv):
    parser = argparse.ArgumentParser(prog="synthcap")
    add_evaluate_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return args.func(args)


@pytest.fixture(scope="module")
def evaluated(world, tmp_path_factory):
    base, _, checkpoint = world
    out = tmp_path_factory.mktemp("tc_out")
    assert run(["evaluate", "--dataset", "totalcapture", "--root", str(base / "tc"), "--checkpoint", str(checkpoint),
                "--cache", str(base / "cache"), "--no-pvh", "--out", str(out), "--overlay-frames", "0,6"]) == 0
    return out


def _per_take(out) -> dict[tuple[str, str], float]:
    """(method, take) -> MPJPE mm, unrounded, from the command's summary.json."""
    summary = json.loads((out / "summary.json").read_text())
    return {tuple(key.split("/")): value["mpjpe_mm"] for key, value in summary.items()}


def _synthetic_scores(checkpoint, paths, out) -> dict[tuple[str, str], float]:
    """(method, take) -> MPJPE mm of the original synthetic takes with the same checkpoint."""
    pipeline, rows = load_pipeline(checkpoint, "tc17")
    files = predict_takes(pipeline, rows, paths, "tc17", out, log=lambda _: None)
    evaluation = Evaluation("tc17")
    for path in paths:
        with open_take(path) as take:
            evaluate_take(take, EvalConfig(tri_cpm=False, predictions=files), evaluation)
    return {(r.method, r.take): r.errors.mean() for r in evaluation.results}


def test_the_command_writes_the_papers_table(evaluated, capsys):
    table = (evaluated / "table.csv").read_text().splitlines()
    assert table[0] == "Approach,Seen W2,Seen FS3,Seen A3,Unseen W2,Unseen FS3,Unseen A3,Mean"
    rows = [line.split(",") for line in table[1:]]
    assert rows and "Tri-CPM" not in [r[0] for r in rows]
    for row in rows:
        values = [float(v) for v in row[1:]]
        assert all(0 < v < 2000 for v in values), row
    notes = (evaluated / "notes.txt").read_text()
    assert "Tri-CPM: left out" in notes and "6 sequence(s)" in notes
    assert "| Approach | Seen W2 | Seen FS3 | Seen A3 | Unseen W2 |" in (evaluated / "table.md").read_text()
    for name in ("s1_walking2", "s1_freestyle3", "s1_acting3", "s4_walking2", "s4_freestyle3", "s4_acting3"):
        assert (evaluated / "plots" / f"{name}.png").stat().st_size > 5_000
        assert (evaluated / "overlays" / f"{name}_f00006_v0.png").exists()
    names = sorted(p.name for p in (evaluated / "predictions").iterdir())
    assert len(names) == len(rows)
    with np.load(evaluated / "predictions" / names[0]) as z:
        assert sorted(z.files)[0] == "s1_acting3" and z["s4_walking2"].shape == (FRAMES, 17, 3)


def test_round_trip_gives_the_numbers_of_the_synthetic_takes(world, evaluated, tmp_path):
    """The exported-and-imported takes score like the takes they came from (within 1 mm)."""
    _, originals, checkpoint = world
    imported = _per_take(evaluated)
    assert {m for m, _ in imported} == {"Solved IMU", "IMU-LSTM"}  # the rows of a raw IMU-LSTM checkpoint
    for subject, takes in originals.items():
        for sequence, kind in TEST_OF.items():
            synthetic = _synthetic_scores(checkpoint, [takes[kind]], tmp_path / subject / kind)
            for (method, _), value in synthetic.items():
                mine = imported[(method, f"{subject.lower()}_{sequence}")]
                print(f"{method} {subject} {sequence}: synthetic {value:.3f} mm, imported {mine:.3f} mm")
                assert abs(value - mine) < 1.0


def _perfect_detections(root, take, path):
    """An npz of 2D detections at the projected tc17 ground truth of ``take`` in every camera."""
    cameras = read_cameras(root / "calibration.cal")  # the file's Y-up world -> synthcap's Z-up world
    gt = select_joints(read_take(take).joints, "tc17")
    pixels = CameraArray.from_cameras(cameras).project(gt).pixels  # (8, T, 17, 2) native pixels
    np.savez(path, pixels=pixels, confidence=np.ones(pixels.shape[:3]))


def test_tri_cpm_from_imported_detections(world, tmp_path):
    """Detections at the projected ground truth, given to the import with a camera subset and
    a frame step, triangulate back onto the imported take's ground truth."""
    base, originals, _ = world
    _perfect_detections(base / "tc", originals["S1"]["walk"], tmp_path / "det.npz")  # walking2 = the walk take
    options = TotalCaptureOptions(cameras=(1, 3, 5, 7), frame_step=2, detections=str(tmp_path / "det.npz"), pvh=False)
    [path] = import_totalcapture(base / "tc", tmp_path / "cache", [("S1", "walking2")], options, progress=False)
    with open_take(path) as take:
        assert take.num_frames == FRAMES // 2 and take.info.num_views == 4
        points = tri_cpm_real(take, "tc17")
        truth = select_joints(np.asarray(take.joints), "tc17")
        assert np.abs(points - truth).max() < 1e-3  # metres
        tc16 = tri_cpm_real(take, "tc16")
        assert np.isnan(tc16[:, 7]).all() and np.isfinite(tc16[:, 0]).all()  # Spine: OpenPose has none
    plain = import_totalcapture(base / "tc", tmp_path / "plain", [("S1", "walking2")], TotalCaptureOptions(pvh=False),
                                progress=False)
    with open_take(plain[0]) as take:
        assert tri_cpm_real(take, "tc17") is None


def test_the_command_evaluates_tri_cpm_with_detections(world, tmp_path):
    base, originals, checkpoint = world
    for sequence, kind in TEST_OF.items():
        _perfect_detections(base / "tc", originals["S4"][kind], tmp_path / f"det_s4_{sequence}.npz")
    argv = ["evaluate", "--dataset", "totalcapture", "--root", str(base / "tc"), "--checkpoint", str(checkpoint),
            "--subjects", "S4", "--no-pvh", "--rows", "Solved IMU", "--out", str(tmp_path / "out"), "--detections"]
    assert run(argv + [str(tmp_path / "det_{take}.npz")]) == 0
    table = (tmp_path / "out" / "table.csv").read_text().splitlines()
    assert table[0] == "Approach,Unseen W2,Unseen FS3,Unseen A3,Mean"
    assert [r.split(",")[0] for r in table[1:]] == ["Tri-CPM", "Solved IMU"]
    assert all(float(v) < 0.5 for v in table[1].split(",")[1:])  # perfect detections: millimetre-exact
    assert "left out" not in (tmp_path / "out" / "notes.txt").read_text()
    with pytest.raises(ConfigError, match="same 2D detections"):
        run(argv + [str(tmp_path / "det_s4_walking2.npz")])


def test_bad_arguments(world, tmp_path):
    base, _, checkpoint = world
    with pytest.raises(ConfigError, match="--root and --checkpoint"):
        run(["evaluate", "--dataset", "totalcapture", "--out", str(tmp_path)])
    with pytest.raises(ConfigError, match="need --dataset totalcapture"):
        run(["evaluate", str(base), "--out", str(tmp_path), "--checkpoint", str(checkpoint)])
    with pytest.raises(ConfigError, match="cameras 1-8"):
        run(["evaluate", "--dataset", "totalcapture", "--root", str(base / "tc"), "--checkpoint", str(checkpoint),
             "--out", str(tmp_path), "--cameras", "0,2"])
    with pytest.raises(InputFormatError, match="none of the test split"):
        run(["evaluate", "--dataset", "totalcapture", "--root", str(base / "synthetic"), "--checkpoint",
             str(checkpoint), "--out", str(tmp_path)])


def test_vision_round_trip_through_videos_and_the_pvh(tmp_path):
    """A PVH convnet checkpoint through the command: matte videos decoded (mp4v), the PVH
    computed at import from them and read from the cache give the synthetic take's numbers
    within 1 mm. (Compression returns full mattes as ~253/255; over the 8-view product that
    lost ~6 % of the hull's mass until the reader snapped near-0/1 values: measured here.)"""
    spec = TakeSpec(name="vision_walk", motion="procedural:walk?seconds=3&seed=3", seed=5, width=64, height_px=48,
                    frames=(0, 3), imu_preset="xsens", detector="none", store_rgb=True, pvh=True)
    with TakeSynthesizer(spec) as synth:
        take = write_take(tmp_path / "synthetic" / "vision_walk.h5", synth)
    export_totalcapture([take, take], tmp_path / "tc", subject="S2")  # walking1, walking2
    table = {"stage": "pvh_net", "size": "small", "out_dir": str(tmp_path / "pvh"), "seed": 3,
             "model": {"pvh_net": {"conv": [8, 8, 8, 8], "fc": [32, 32]}}, "data": {"train": str(take)},
             "optim": {"batch_size": 3, "steps": 20}, "augment": False,  # fit the 3 frames: a convnet that sees them
             "log": {"progress": False, "checkpoint_every": 0}}
    run_stage(stage_config_from_dict(table), resume=False, device="cpu")
    checkpoint, out = checkpoint_path(tmp_path / "pvh"), tmp_path / "eval"
    assert run(["evaluate", "--dataset", "totalcapture", "--root", str(tmp_path / "tc"), "--checkpoint",
                str(checkpoint), "--subjects", "S2", "--out", str(out)]) == 0
    assert (out / "table.csv").read_text().splitlines()[0] == "Approach,Seen W2,Mean"
    imported = _per_take(out)
    synthetic = _synthetic_scores(checkpoint, [take], tmp_path / "pred")
    assert {m for m, _ in synthetic} == {m for m, _ in imported} == {"PVH", "Solved IMU"}
    for (method, _), value in synthetic.items():
        mine = imported[(method, "s2_walking2")]
        print(f"{method}: synthetic {value:.3f} mm, imported {mine:.3f} mm")
        assert abs(value - mine) < 1.0
    (original, _), (cached, _) = read_pvh(take), read_pvh(out / "cache" / "s2_walking2.h5")
    ratio = cached.sum() / original.sum()
    print(f"PVH mass imported / synthetic: {ratio:.3f}")
    assert 0.97 < ratio < 1.01 and np.abs(cached - original).mean() < 1e-3


def test_imu_only_sequences_give_the_imu_rows(world, tmp_path):
    """Real-convention IMU-only sequences (Vicon + Xsens files, no video, no calibration.cal):
    a raw IMU-LSTM checkpoint gives both IMU rows; a PVH checkpoint gives the Solved IMU row,
    its PVH row left out with one line saying why."""
    from totalcapture_real import write_real_take

    _, _, imu_checkpoint = world
    write_real_take(tmp_path / "tc", seconds=3.0, seed=1, subject="S1", sequence="acting3")
    write_real_take(tmp_path / "tc", seconds=3.0, seed=2, subject="S4", sequence="walking2", calib_files=False)
    spec = TakeSpec(name="pvh_walk", motion="procedural:walk?seconds=3&seed=3", seed=5, width=64, height_px=48,
                    frames=(0, 3), imu_preset="xsens", detector="none", pvh=True)
    with TakeSynthesizer(spec) as synth:
        take = write_take(tmp_path / "synthetic" / "pvh_walk.h5", synth)
    table = {"stage": "pvh_net", "size": "small", "out_dir": str(tmp_path / "pvh"), "seed": 3,
             "model": {"pvh_net": {"conv": [8, 8, 8, 8], "fc": [32, 32]}}, "data": {"train": str(take)},
             "optim": {"batch_size": 3, "steps": 2}, "log": {"progress": False, "checkpoint_every": 0}}
    run_stage(stage_config_from_dict(table), resume=False, device="cpu")
    common = ["evaluate", "--dataset", "totalcapture", "--root", str(tmp_path / "tc"), "--cache", str(tmp_path / "cache")]
    with pytest.raises(InputFormatError, match="calib_imu_ref"):  # S4 has no calibration files: estimate it
        run(common + ["--checkpoint", str(imu_checkpoint), "--out", str(tmp_path / "fail")])
    for checkpoint, out, rows in ((imu_checkpoint, tmp_path / "imu", ["Solved IMU", "IMU-LSTM"]),
                                  (checkpoint_path(tmp_path / "pvh"), tmp_path / "pvh_eval", ["Solved IMU"])):
        assert run(common + ["--checkpoint", str(checkpoint), "--out", str(out), "--imu-calibration", "estimate",
                             "--calibration-frames", "120"]) == 0
        table = (out / "table.csv").read_text().splitlines()
        assert table[0].startswith("Approach,Seen A3,") and "Unseen W2" in table[0]
        assert [r.split(",")[0] for r in table[1:]] == rows
        solved = dict(zip(table[0].split(","), table[1].split(",")))
        assert 0 < float(solved["Seen A3"]) < 80 and 0 < float(solved["Unseen W2"]) < 80
        assert (out / "plots" / "s1_acting3.png").exists() and not (out / "overlays").exists()
    notes = (tmp_path / "pvh_eval" / "notes.txt").read_text()
    assert "PVH: left out: s1_acting3, s4_walking2 have no video (IMU and Vicon files only)" in notes
    assert "left out" not in (tmp_path / "imu" / "notes.txt").read_text().replace("Tri-CPM: left out", "")
    # predict-rows over the imported takes: the IMU rows, the PVH row refused when asked for
    from synthcap.eval.predict_rows import predict_rows

    lines = []
    rows = predict_rows(tmp_path / "cache", checkpoint_path(tmp_path / "pvh"), log=lines.append)
    assert list(rows) == ["Solved IMU"] and rows["Solved IMU"]["s1_acting3"].shape == (180, 17, 3)
    assert lines == ["PVH: left out (s1_acting3, s4_walking2 have no video)"]
    with pytest.raises(ConfigError, match=r"rows \['PVH'\] need video"):
        predict_rows(tmp_path / "cache", checkpoint_path(tmp_path / "pvh"), rows=["PVH"])
