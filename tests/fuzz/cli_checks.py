"""Hostile ``synthcap`` command lines, each run as a user would, under an 8 GB address-space
cap and a 60 s limit. The promise: a bad input ends with exit status 2 and one line
``synthcap <cmd>: error: ...`` (argparse's own usage errors: status 2, usage + error line).

Outcomes: ``error`` (status 2, one line), ``crash`` (a traceback or another status),
``accepted`` (status 0 on a bad input), ``hang`` (past the limit; killed)."""

from __future__ import annotations

import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any


MEMORY_BYTES = 8 * 2**30
LIMIT_S = 60.0


def _files(root: Path) -> dict[str, Path]:
    """The bad (and a few good) inputs the command lines name."""
    from fuzz.seeds import write_seeds

    seeds = write_seeds(root / "seeds")
    f: dict[str, Path] = {"dir": root / "a_folder", "empty": root / "empty.bvh", "garbage_h5": root / "garbage.h5"}
    f["dir"].mkdir()
    f["empty"].write_text("")
    f["garbage_h5"].write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(range(256)) * 8)
    good_bvh = seeds["bvh"][0]
    f["good_bvh"], f["take"] = good_bvh, seeds["take"][0]
    text = good_bvh.read_text(encoding="latin-1")
    for name, old, new in (("frames_sup", "Frames: ", "Frames: 1\u00b2"), ("channels_sup", "CHANNELS 3", "CHANNELS \u00b3")):
        f[name] = root / f"{name}.bvh"
        f[name].write_bytes(text.replace(old, new, 1).encode("latin-1"))
    f["amc_alone"] = root / "lonely" / "walk.amc"
    f["amc_alone"].parent.mkdir()
    shutil.copyfile(seeds["amc"][0], f["amc_alone"])
    f["asf"], f["amc_sup"] = seeds["asf"][0], root / "sup.amc"
    f["amc_sup"].write_bytes(seeds["amc"][0].read_bytes().replace(b"\n2\n", "\n2\u00b2\n".encode(), 1))
    truncated = root / "truncated.h5"
    truncated.write_bytes(f["take"].read_bytes()[: f["take"].stat().st_size // 2])
    f["truncated_h5"] = truncated
    partial = root / "t.h5.1234.partial"
    shutil.copyfile(f["take"], partial)
    f["partial"] = partial
    f["garbage_npz"] = root / "garbage.npz"
    f["garbage_npz"].write_bytes(b"PK\x03\x04" + b"\x00" * 100)
    f["garbage_pt"] = root / "garbage.pt"
    f["garbage_pt"].write_bytes(b"\x80\x02not a checkpoint")
    f["garbage_toml"] = root / "garbage.toml"
    f["garbage_toml"].write_text("[optim\nlr = = 1\n")
    # a config whose valid form makes one 6-frame take at 48x40 (well within the limit); each
    # check changes one value
    base = "\n".join(["seed = 0", "[output]", f'dir = "{root / "out"}"', "width = 48", "height = 40", "[takes]",
                      "per_motion = 1", "frames = [0, 6]", "[[motions]]", 'source = "procedural:tpose?seconds=1&seed=1"',
                      "weight = 1.0", "[cameras]", 'rigs = ["human36m"]', "[vision]", "semantic_sigma = 1.0",
                      "occluders = [0, 2]"]) + "\n"
    for name, change in (
        ("valid", ("", "")), ("per_motion", ("per_motion = 1", "per_motion = 999999999")),
        ("weight_inf", ("weight = 1.0", "weight = inf")), ("weight_nan", ("weight = 1.0", "weight = nan")),
        ("seed_neg", ("seed = 0", "seed = -1")), ("width_huge", ("width = 48", "width = 1000000")),
        ("sigma_inf", ("semantic_sigma = 1.0", "semantic_sigma = inf")),
        ("occluders", ("occluders = [0, 2]", "occluders = [0, 1000000000000]")),
        ("speed", ("seconds=1&seed=1", "seconds=1&speed=fast")), ("seconds", ("seconds=1&seed=1", "seconds=1e9&seed=1")),
    ):  # fmt: skip
        f[name] = root / f"{name}.toml"
        f[name].write_text(base.replace(*change, 1))
    f["yaml_keys"] = root / "keys.yaml"
    f["yaml_keys"].write_text("output: {1: 2}\n")
    tc = root / "tc"
    (tc / "S1" / "imu").mkdir(parents=True)
    (tc / "calibration.cal").write_text("8 1\n0 1079 0 1919\n1e308 1e308 960 540\n0\n1 0 0\n0 1 0\n0 0 1\n0 0 3\n")
    bad_calib = tc / "S1" / "imu" / "s1_walking2_calib_imu_ref.txt"
    bad_calib.write_bytes(seeds["imu_calibration"][0].read_bytes().replace(b"\n", b"\xff\n", 2))
    f["tc"] = tc
    return f


def checks(f: dict[str, Path]) -> list[tuple[str, list[str]]]:
    """``(name, argv)`` of every hostile command line."""
    out = str(f["dir"].parent / "out")
    take = str(f["take"])
    return [
        ("replay missing file", ["replay", "nowhere.bvh"]),
        ("replay a folder", ["replay", str(f["dir"])]),
        ("replay empty BVH", ["replay", str(f["empty"])]),
        ("replay Frames: 1²N", ["replay", str(f["frames_sup"])]),
        ("replay CHANNELS ³", ["replay", str(f["channels_sup"])]),
        ("replay seed=-1", ["replay", "procedural:walk?seed=-1"]),
        ("replay speed=fast", ["replay", "procedural:walk?seconds=3&speed=fast"]),
        ("replay seconds=1e9", ["replay", "procedural:walk?seconds=1e9"]),
        ("replay rom seconds=1e7", ["replay", "procedural:rom?seconds=1e7"]),
        ("replay walk seconds=600 --fps 10000", ["replay", "procedural:walk?seconds=600", "--fps", "10000"]),
        ("replay --fps -5", ["replay", "procedural:tpose?seconds=1", "--fps", "-5"]),
        ("replay --fps nan", ["replay", "procedural:tpose?seconds=1", "--fps", "nan"]),
        ("replay --fps 1e9", ["replay", "procedural:tpose?seconds=1", "--fps", "1e9"]),
        ("replay unknown kind", ["replay", "procedural:dance"]),
        ("replay AMC without ASF", ["replay", str(f["amc_alone"])]),
        ("replay AMC frame 2²", ["replay", f"{f['asf']}:{f['amc_sup']}"]),
        ("replay garbage h5", ["replay", str(f["garbage_h5"])]),
        ("replay procedural --units cm", ["replay", "procedural:tpose?seconds=1", "--units", "cm"]),
        ("replay AMC --units cm", ["replay", f"{f['asf']}:{f['asf'].with_suffix('.amc')}", "--units", "cm"]),
        ("replay --body nowhere", ["replay", "procedural:tpose?seconds=1", "--body", "nowhere"]),
        ("replay --units 1e-300", ["replay", str(f["good_bvh"]), "--units", "1e-300"]),
        ("replay --out under a file", ["replay", "procedural:tpose?seconds=1", "--out", f"{f['empty']}/j.npz"]),
        ("imu --preset nowhere", ["imu", "procedural:tpose?seconds=1", "--preset", "nowhere", "--out", out]),
        ("imu --tpose-seconds -1", ["imu", "procedural:tpose?seconds=1", "--tpose-seconds", "-1", "--out", out]),
        ("imu --tpose-seconds 1e9", ["imu", "procedural:tpose?seconds=1", "--tpose-seconds", "1e9", "--out", out]),
        ("imu --skip-frames -3", ["imu", "procedural:tpose?seconds=1", "--skip-frames", "-3", "--out", out]),
        ("imu --skip-frames 999999", ["imu", "procedural:tpose?seconds=1", "--skip-frames", "999999", "--out", out]),
        ("imu missing file", ["imu", "nowhere.bvh", "--out", out]),
        ("imu seconds=1e6", ["imu", "procedural:walk?seconds=1e6", "--out", out]),
        ("demo --seconds -1", ["demo", "--seconds", "-1", "--out", out]),
        ("demo --seconds 1e9", ["demo", "--seconds", "1e9", "--out", out]),
        ("demo --seconds nan", ["demo", "--seconds", "nan", "--out", out]),
        ("generate missing config", ["generate", "nowhere.toml"]),
        ("generate per_motion 999999999", ["generate", str(f["per_motion"]), "--no-progress"]),
        ("generate YAML {1: 2}", ["generate", str(f["yaml_keys"]), "--no-progress"]),
        ("generate weight inf", ["generate", str(f["weight_inf"]), "--no-progress"]),
        ("generate weight nan", ["generate", str(f["weight_nan"]), "--no-progress"]),
        ("generate seed -1", ["generate", str(f["seed_neg"]), "--no-progress"]),
        ("generate width 1e6", ["generate", str(f["width_huge"]), "--no-progress"]),
        ("generate semantic_sigma inf", ["generate", str(f["sigma_inf"]), "--no-progress"]),
        ("generate occluders 1e12", ["generate", str(f["occluders"]), "--no-progress"]),
        ("generate speed=fast", ["generate", str(f["speed"]), "--no-progress"]),
        ("generate seconds=1e9", ["generate", str(f["seconds"]), "--no-progress"]),
        ("generate --shard 3/2", ["generate", str(f["valid"]), "--shard", "3/2"]),
        ("generate --shard x", ["generate", str(f["valid"]), "--shard", "x"]),
        ("generate --workers 0", ["generate", str(f["valid"]), "--workers", "0"]),
        ("inspect missing", ["inspect", "nowhere.h5"]),
        ("inspect garbage h5", ["inspect", str(f["garbage_h5"])]),
        ("inspect truncated take", ["inspect", str(f["truncated_h5"])]),
        ("inspect partial take", ["inspect", str(f["partial"])]),
        ("export garbage h5", ["export-totalcapture", str(f["garbage_h5"]), out]),
        ("export empty folder", ["export-totalcapture", str(f["dir"]), out]),
        ("evaluate garbage h5", ["evaluate", str(f["garbage_h5"]), "--out", out]),
        ("evaluate missing predictions", ["evaluate", take, "--out", out, "--predictions", "X=nowhere.npz"]),
        ("evaluate garbage predictions", ["evaluate", take, "--out", out, "--predictions", f"X={f['garbage_npz']}"]),
        ("infer missing checkpoint", ["infer", take, "--checkpoint", "nowhere.pt", "--out", f"{out}/p.npz"]),
        ("infer garbage checkpoint", ["infer", take, "--checkpoint", str(f["garbage_pt"]), "--out", f"{out}/p.npz"]),
        ("train missing stage", ["train", "nowhere.toml"]),
        ("train garbage stage", ["train", str(f["garbage_toml"])]),
        ("fit-prior garbage take", ["fit-prior", str(f["garbage_h5"]), "--out", f"{out}/prior.npz"]),
        ("solve-imu garbage prior", ["solve-imu", take, "--out", out, "--prior", str(f["garbage_npz"])]),
        ("import-totalcapture missing root", ["import-totalcapture", "nowhere", "--out", out]),
        # (--list only names the sequences found, it reads none: exit 0 on these files is right)
        ("import-totalcapture bad files", ["import-totalcapture", str(f["tc"]), "--out", out]),
        ("finetune missing checkpoint", ["finetune", "nowhere.pt", "--out", out, "--root", str(f["tc"])]),
    ]


def _cap() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_BYTES, MEMORY_BYTES))


def run_one(argv: list[str], cwd: Path) -> tuple[str, str, float]:
    """``(outcome, detail, seconds)`` of one command line (module docstring)."""
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "synthcap", *argv], cwd=cwd, env=env, preexec_fn=_cap,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        _, err = proc.communicate(timeout=LIMIT_S)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, 9)
        proc.communicate()
        return "hang", f"> {LIMIT_S:g} s", time.perf_counter() - t0
    seconds = time.perf_counter() - t0
    lines = [ln for ln in err.decode("utf-8", "replace").splitlines() if ln.strip()]
    ours = [ln for ln in lines if ln.startswith("synthcap ") and ": error: " in ln]
    usage = lines and lines[0].startswith("usage:") and lines[-1].startswith("synthcap")
    if proc.returncode == 2 and (len(ours) == 1 and len(lines) == 1 or usage):
        return "error", (ours or lines)[-1][:160], seconds
    if proc.returncode == 0:
        return "accepted", "exit status 0", seconds
    last = lines[-1][:160] if lines else ""
    return "crash", f"exit status {proc.returncode}: {last}", seconds


def run_cli_checks() -> dict[str, Any]:
    root = Path(tempfile.mkdtemp(prefix="fuzz_cli_"))
    try:
        results = []
        for name, argv in checks(_files(root)):
            outcome, detail, seconds = run_one(argv, root)
            results.append({"check": name, "outcome": outcome, "detail": detail, "seconds": round(seconds, 1)})
            print(f"  cli {name}: {outcome} ({seconds:.1f} s) {detail}", flush=True)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    counts = {k: sum(r["outcome"] == k for r in results) for k in ("error", "accepted", "crash", "hang")}
    print(f"cli checks: {len(results)}: " + ", ".join(f"{v} {k}" for k, v in counts.items()), flush=True)
    return {"checks": len(results), **counts, "results": results}

