"""synthcap inspect: schema summary and the contact sheet PNG of a real generated take."""

from __future__ import annotations

import argparse

import cv2
import numpy as np
import pytest

from synthcap.data.hdf5_take import TakeFileError, write_take
from synthcap.cli.inspect import add_inspect_parser
from synthcap.data.inspect_take import schema_lines
from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer


@pytest.fixture(scope="module")
def take_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("inspect") / "i.h5"
    spec = TakeSpec("i", "procedural:walk?seconds=3", seed=2, rig="human36m", width=64, height_px=48, frames=(0, 16),
                    store_labels=True)
    with TakeSynthesizer(spec) as synth:
        write_take(path, synth)
    return path


def test_inspect_prints_schema_and_writes_a_contact_sheet(take_file, tmp_path, capsys):
    parser = argparse.ArgumentParser()
    add_inspect_parser(parser.add_subparsers(dest="command"))
    out = tmp_path / "sheet.png"
    args = parser.parse_args(["inspect", str(take_file), "--frame", "5", "--out", str(out)])
    assert args.func(args) == 0
    printed = capsys.readouterr().out
    for needle in ("@schema_version     1", "/mattes", "(16, 4, 48, 64)", "/semantic", "/imu/gyro", "/labels"):
        assert needle in printed
    image = cv2.imread(str(out))
    assert image is not None and image.shape[0] > 500 and image.shape[1] > 500
    # Not blank: the matte panels and the IMU traces put ink on the page.
    assert (image < 128).mean() > 0.05 and len(np.unique(image.reshape(-1, 3), axis=0)) > 50


def test_inspect_refuses_a_non_take(tmp_path):
    with pytest.raises(TakeFileError):
        schema_lines(tmp_path / "missing.h5")
