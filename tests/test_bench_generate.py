"""scripts/bench_generate.py beside an older checkout: it finds that version's generator and
compares take files whose schemas differ (a dataset added since) instead of failing."""

import importlib.util
from pathlib import Path

import h5py
import numpy as np

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "bench_generate.py"


def load_script():
    spec = importlib.util.spec_from_file_location("bench_generate", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_generator_modules_of_this_checkout():
    bench = load_script()
    assert bench.generator_module("generate").__name__ == "synthcap.synth.generate"
    assert hasattr(bench.generator_module("generate_config"), "plan_takes")


def test_compare_takes_names_datasets_of_one_side_and_differences(tmp_path):
    bench = load_script()
    ours, ref = tmp_path / "ours", tmp_path / "ref"
    ours.mkdir(), ref.mkdir()
    with h5py.File(ours / "t.h5", "w") as a, h5py.File(ref / "t.h5", "w") as b:
        for f in (a, b):
            f["same"] = np.arange(4.0)
            f["name"] = "take"
        a["pvh"], b["pvh"] = np.array([0.5, 0.25]), np.array([0.5, 0.2500305])
        a["performer/offsets"] = np.zeros(3)  # added since the reference
        b["old_only"] = np.ones(2)
    lines = bench.compare_takes(ours, ref)
    assert any("only in ours: performer/offsets" in line for line in lines)
    assert any("only in the reference: old_only" in line for line in lines)
    assert any("pvh: 1 of 2 elements differ" in line for line in lines)
    assert not any("same" in line or " name" in line for line in lines)
