"""Coverage-guided fuzzing of every parser with atheris (libFuzzer) in one process.

An input's first byte picks the target (``TARGET_NAMES[byte % n]``), the rest is the file
content (for the procedural target: the source string). The corpus starts with every
target's seed files so prefixed. A crash or accepted garbage (:func:`fuzz.targets.run_trial`)
is raised as :class:`FuzzFinding`, which libFuzzer reports with the input it saved.
Two targets call a cheaper reader than the harness, so that one slow input cannot eat the
time of the others: procedural sources are parsed (not generated) and generator configs
are validated (not planned).

    python tests/fuzz/atheris_run.py WORKDIR -runs=4000 -seed=1 -max_total_time=30
"""

from __future__ import annotations

import os
import sys
import tempfile
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "egl")

import atheris  # noqa: E402

with atheris.instrument_imports(include=["synthcap"]):
    import synthcap.body.shapes  # noqa: F401
    import synthcap.cameras.calibration_file  # noqa: F401
    import synthcap.cameras.rigs  # noqa: F401
    import synthcap.synth.generate_config  # noqa: F401
    import synthcap.data.hdf5_take  # noqa: F401
    import synthcap.imu.formats  # noqa: F401
    import synthcap.motion.asf_amc  # noqa: F401
    import synthcap.motion.bvh  # noqa: F401
    import synthcap.motion.dm_cmu  # noqa: F401
    import synthcap.motion.procedural.query  # noqa: F401
    import synthcap.motion.sources  # noqa: F401
    import synthcap.vision.openpose  # noqa: F401

from fuzz.seeds import write_seeds  # noqa: E402
from fuzz.targets import TARGETS, Target, run_trial  # noqa: E402

# the issue-17 parsers (those of other modules are fuzzed by scripts/fuzz.py only)
TARGET_NAMES = tuple(n for n, t in TARGETS.items() if t.owner == "issue17" and t.kind != "gap")  # gap: see harness


class FuzzFinding(Exception):
    """A parser crashed or accepted garbage on the input libFuzzer saved."""


def _quick(target: Target) -> Target:
    from dataclasses import replace

    from synthcap.synth.generate_config import load_config
    from synthcap.motion.procedural.query import parse_procedural

    if target.name == "procedural":
        return replace(target, parse=lambda s, files: parse_procedural(s), check=lambda r: None)
    if target.name.startswith("generate_"):
        return replace(target, parse=lambda p, files: load_config(p), check=lambda r: None)
    return target


def main() -> None:
    warnings.simplefilter("ignore")
    work = Path(sys.argv[1])
    seeds = write_seeds(work / "seeds")
    corpus = work / "corpus"
    corpus.mkdir(exist_ok=True)
    for k, name in enumerate(TARGET_NAMES):
        for j, value in enumerate(seeds[TARGETS[name].seeds[0]]):
            data = value.encode() if isinstance(value, str) else Path(value).read_bytes()
            (corpus / f"{name}_{j}").write_bytes(bytes([k]) + data)
    targets = [_quick(TARGETS[n]) for n in TARGET_NAMES]
    trial = Path(tempfile.mkdtemp(dir=work, prefix="trial_"))

    def one_input(data: bytes) -> None:
        if not data:
            return
        target = targets[data[0] % len(targets)]
        files = {key: seeds[key] for key in target.seeds}
        if target.kind == "source":
            value = data[1:].decode("utf-8", "replace")
        else:
            first = Path(seeds[target.seeds[0]][0])
            value = trial / first.name
            value.write_bytes(data[1:])
            files = {**files, target.seeds[0]: [value] + list(files[target.seeds[0]][1:])}
        outcome, detail = run_trial(target, value, files)
        if outcome in ("crash", "garbage"):
            raise FuzzFinding(f"{target.name}: {outcome}: {detail}")

    atheris.Setup([sys.argv[0], str(corpus), *sys.argv[2:]], one_input)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
