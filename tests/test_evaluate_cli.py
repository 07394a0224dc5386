"""``synthcap evaluate`` end to end on two generated takes (seen and unseen subject, walk and
random motion): tables in the paper's layout, per-frame plots, overlays, stored predictions."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from synthcap.data.hdf5_take import read_take, write_take
from synthcap.data.sample import select_joints
from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer
from synthcap.errors import InputFormatError
from synthcap.cli.evaluate import add_evaluate_parser

SPECS = (
    TakeSpec("walk_male", "procedural:walk?seconds=3&seed=1", seed=5, body="male", width=240, height_px=136,
             frames=(0, 16), detector="openpose_like", store_labels=True, occlusion="labels"),
    TakeSpec("random_female", "procedural:random?seconds=3&seed=2", seed=6, body="female", width=240, height_px=136,
             frames=(0, 12), detector="openpose_like"),
)


@pytest.fixture(scope="module")
def takes(tmp_path_factory):
    folder = tmp_path_factory.mktemp("takes")
    for spec in SPECS:
        with TakeSynthesizer(spec) as synth:
            write_take(folder / f"{spec.name}.h5", synth)
    return folder


def run(argv):
    parser = argparse.ArgumentParser(prog="synthcap")
    add_evaluate_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return args.func(args)


def test_evaluate_writes_tables_plots_overlays_and_predictions(takes, tmp_path):
    offsets = {}
    for spec in SPECS:
        gt = select_joints(read_take(takes / f"{spec.name}.h5").joints, "tc17")
        pred = gt.copy()
        pred[:, 4, 2] += 0.017  # Head 17 mm off: root-relative MPJPE exactly 1 mm
        offsets[spec.name] = pred
    np.savez(tmp_path / "shifted.npz", **offsets)
    out = tmp_path / "eval"
    assert run(["evaluate", str(takes), "--out", str(out), "--predictions", f"Shifted={tmp_path / 'shifted.npz'}",
                "--unseen-subjects", "female", "--overlay-frames", "0,5,999"]) == 0
    table = (out / "table.csv").read_text().splitlines()
    assert table[0] == "Approach,Seen random,Seen walk,Unseen random,Unseen walk,Mean"  # takes in file-name order
    tri = table[1].split(",")
    assert tri[0] == "Tri-CPM" and tri[1] == "" and tri[4] == ""  # walk is seen only, random unseen only
    walk, rand, mean = float(tri[2]), float(tri[3]), float(tri[5])
    print(f"Tri-CPM (openpose_like, 240x136): walk {walk} mm, random {rand} mm, mean {mean} mm")
    assert 5 < walk < 120 and 5 < rand < 150 and min(walk, rand) <= mean <= max(walk, rand)
    assert table[2] == "Shifted,,1.0,1.0,,1.0"
    md = (out / "table.md").read_text()
    assert "| Approach | Seen random | Seen walk | Unseen random | Unseen walk | Mean |" in md and "PA-MPJPE" in md
    assert (out / "per_joint.csv").read_text().splitlines()[2].startswith("Shifted,0.0,0.0,0.0,0.0,17.0,")
    for spec in SPECS:
        assert (out / "plots" / f"{spec.name}.png").stat().st_size > 10_000
        assert (out / "overlays" / f"{spec.name}_f00005_v0.png").exists()
        assert not (out / "overlays" / f"{spec.name}_f00999_v0.png").exists()
    with np.load(out / "predictions" / "Tri-CPM.npz") as tri_pred:
        assert tri_pred["walk_male"].shape == (16, 17, 3)
    # deterministic: same takes, same seeds, same table
    run(["evaluate", str(takes), "--out", str(tmp_path / "again"), "--no-tri-cpm", "--predictions",
         f"Tri={out / 'predictions' / 'Tri-CPM.npz'}", "--unseen-subjects", "female"])
    again = (tmp_path / "again" / "table.csv").read_text().splitlines()[1].split(",")
    assert again[1:] == tri[1:]


def test_bad_predictions_name_the_file(takes, tmp_path):
    np.savez(tmp_path / "short.npz", walk_male=np.zeros((3, 17, 3)), random_female=np.zeros((12, 17, 3)))
    with pytest.raises(InputFormatError, match=r"short\.npz.*expected \(16, 17, 3\)"):
        run(["evaluate", str(takes), "--out", str(tmp_path / "o"), "--no-tri-cpm", "--predictions",
             f"X={tmp_path / 'short.npz'}"])
    np.savez(tmp_path / "partial.npz", walk_male=np.zeros((16, 17, 3)))
    with pytest.raises(InputFormatError, match="random_female"):
        run(["evaluate", str(takes), "--out", str(tmp_path / "o"), "--no-tri-cpm", "--predictions",
             f"X={tmp_path / 'partial.npz'}"])
    with pytest.raises(InputFormatError, match="no take files"):
        run(["evaluate", str(tmp_path), "--out", str(tmp_path / "o")])


def test_resimulated_detections_reproduce_the_takes_semantic_channels(takes):
    """With stored labels and labels-only occlusion the re-simulated detections are the
    synthesizer's own: their belief channels equal the stored semantic channels."""
    from synthcap.data.hdf5_take import open_take
    from synthcap.eval.evaluate import EvalConfig, take_detections
    from synthcap.vision.semantic import semantic_channels_from_detections

    spec = SPECS[0]
    with open_take(takes / f"{spec.name}.h5") as take:
        dets = list(take_detections(take, EvalConfig()))
        assert len(dets) == take.num_frames and sum(int(d.occluded.sum()) for d in dets) > 0
        for t in (0, 7, 15):
            channels = semantic_channels_from_detections(dets[t], spec.width, spec.height_px, spec.semantic_mode)
            np.testing.assert_allclose(channels, np.asarray(take.semantic[t]), atol=0.5 / 255 + 1e-6)
        other = list(take_detections(take, EvalConfig(seed=99)))
        assert not np.allclose(other[0].pixels, dets[0].pixels)
