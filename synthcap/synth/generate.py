"""``synthcap generate``: the parallel, sharded, resumable dataset generator.

:func:`generate` plans the takes of a config (:func:`~synthcap.synth.generate_config.plan_takes`),
keeps this shard's (``take index % N == i``), skips takes whose file is complete and was
made from the same inputs (the digest of its :class:`TakeSpec`, the resolved contents of
every asset it names and the synthesis version, :func:`~synthcap.synth.synthesis.input_record`:
a preset file edited since is a changed input), remakes a complete take whose inputs changed
(the summary says which table and keys: ``imu: accelerometer.bias_ramp``; a take made before
takes recorded their inputs is remade as ``not recorded``), and makes the others in ``workers`` processes
(``spawn`` start method, ``MUJOCO_GL=egl``, one renderer per take in each process). Each
take is written to a temporary name and renamed when complete
(:mod:`synthcap.data.hdf5_take`), so an interrupted run (Ctrl-C, a killed worker or parent)
leaves no file that reads as valid and a rerun redoes exactly the unfinished takes.

A take whose motion does not import (:class:`~synthcap.errors.MotionFormatError`, or a rig
with no TotalCapture name table) is reported (a warning on stderr) and skipped; with
``strict=True`` the run stops with the error instead. ``index.json`` in the output folder
lists every complete take there (``takes``) and the takes that failed (``failed``: name,
motion, error); it is written atomically (temporary file + rename) at the start, after each
take and at the end (then rebuilt from every complete take there, all shards), so a run
killed at any moment leaves an index of what it finished.

With ``imu_from`` (``--imu-from DONOR_DIR``), a take to make whose namesake in that folder is a
complete take of the same spec and inputs but for the IMU settings
(:func:`~synthcap.synth.imu_donor.donor_problem`) is made from it: its renders, mattes,
detections and PVH copied, its IMUs simulated anew (:mod:`synthcap.synth.imu_donor`; the same
file a full synthesis writes). A take with no usable donor (none of that name, another seed or
body, a damaged file) is made in full; the summary counts the reused takes and says why each
other one had no donor. A damaged donor is skipped so, not an error that stops the run: a donor
only spares work, and the take made in full is the same file.
"""

from __future__ import annotations

import ctypes
import json
import multiprocessing as mp
import os
import queue
import signal
import sys
import time
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
from tqdm import tqdm

from synthcap.data.hdf5_take import INDEX_FILE, TakeFileError, is_complete, stale_partials, take_inputs_of, write_take
from synthcap.data.provenance import changed_inputs
from synthcap.errors import SynthcapError
from synthcap.synth.generate_config import GenerateConfig, plan_takes, shard_takes
from synthcap.synth.imu_donor import donor_problem, make_take_from_donor
from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer, input_record
from synthcap.text_output import write_text_atomic

INDEX_VERSION = 1
_PR_SET_PDEATHSIG = 1


def default_workers() -> int:
    """The CPU cores this process may run on."""
    return len(os.sched_getaffinity(0))


@dataclass
class GenerateSummary:
    """What a run did. ``failed``: ``(take name, motion source, error)`` of skipped takes;
    ``remade``: ``(take name, what changed)`` of complete takes made again because their
    inputs changed (:func:`~synthcap.data.provenance.changed_inputs` lines); with a donor
    folder (``imu_from``), ``reused``: the takes written from their donor there (IMUs
    simulated anew), ``no_donor``: ``(take name, why)`` of the takes made in full instead."""

    planned: int = 0
    written: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: list[tuple[str, str, str]] = field(default_factory=list)
    remade: list[tuple[str, tuple[str, ...]]] = field(default_factory=list)
    reused: list[str] = field(default_factory=list)
    no_donor: list[tuple[str, str]] = field(default_factory=list)
    imu_from: str = ""
    frames: int = 0
    bytes: int = 0
    seconds: float = 0.0
    setup_cpu: float = 0.0  # worker CPU seconds (all threads) building the takes' synthesizers
    frames_cpu: float = 0.0  # worker CPU seconds making and writing the frames

    @property
    def frames_per_second(self) -> float:
        """Frames written per second of the run's wall time (0 before it has run)."""
        return self.frames / self.seconds if self.seconds > 0 else 0.0

    def lines(self) -> list[str]:
        """The summary as text lines: takes, frames, bytes, time, then the failed takes grouped
        by motion and error and the remade takes grouped by what changed."""
        out = [
            f"takes       {len(self.written)} written, {len(self.skipped)} already complete, "
            f"{len(self.failed)} failed, of {self.planned} in this shard",
            f"frames      {self.frames} ({self.frames_per_second:.1f} frames/s)",
            f"bytes       {self.bytes:,} ({self.bytes / 2**20:.1f} MiB)",
            f"time        {self.seconds:.1f} s",
        ]
        by_source: dict[tuple[str, str], list[str]] = {}
        for name, source, error in self.failed:
            by_source.setdefault((source, error), []).append(name)
        for (source, error), names in by_source.items():
            out.append(f"failed      {source} ({len(names)} takes skipped: {', '.join(names)}): {error}")
        by_change: dict[tuple[str, ...], list[str]] = {}
        for name, changes in self.remade:
            by_change.setdefault(changes, []).append(name)
        for changes, names in by_change.items():
            out.append(f"remade      {_names(names)}: inputs changed: {'; '.join(changes)}")
        if self.imu_from:
            out.append(f"reused      {len(self.reused)} of {len(self.written)} takes written from their donor in "
                       f"{self.imu_from} (renders, mattes, detections, PVH copied; IMUs simulated anew), "
                       f"{len(self.no_donor)} made in full")
        for name, why in self.no_donor:
            out.append(f"no donor    {name}: {why}")
        return out


def _names(names: list[str]) -> str:
    return ", ".join(names[:5]) + (f", ... ({len(names)} takes)" if len(names) > 5 else "")


# ---------------------------------------------------------------------- worker side
_progress: Any = None


def _init_worker(progress_queue: Any) -> None:
    global _progress
    _progress = progress_queue
    os.environ["MUJOCO_GL"] = os.environ.get("MUJOCO_GL", "egl")
    os.environ.setdefault("LP_NUM_THREADS", "1")
    # One worker per core: torch's intra-op threads (the PVH) would only contend with the
    # other workers (and spin while waiting for them).
    import torch  # deferred: torch is heavy (the parent never needs it)

    torch.set_num_threads(1)
    # Die with the parent (SIGKILL of the parent must not leave orphans writing takes).
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):
        pass
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def make_take(spec_dict: dict[str, Any], path: str, donor: str | None = None) -> dict[str, Any]:
    """Synthesise one take and write it to ``path`` (runs in a worker).

    Args:
        spec_dict: the take's ``TakeSpec.to_dict()``.
        path: the take file to write (stale ``.partial`` files of it are removed first).
        donor: a take file of the same spec but for the IMU settings (checked by
            :func:`~synthcap.synth.imu_donor.donor_problem`): the take is made from it
            (:func:`~synthcap.synth.imu_donor.make_take_from_donor`), or in full when the
            donor turns out damaged.

    Returns:
        ``{"name", "path", "frames", "bytes", "seconds", "setup_cpu", "frames_cpu"}`` (times
        in s; with ``donor`` also ``"donor"``: True when made from it, else ``"donor_error"``:
        why not), or ``{"name", "motion", "error"}`` when building the synthesizer raises a
        SynthcapError (e.g. the motion does not import).
    """
    spec = TakeSpec.from_dict(spec_dict)
    for stale in stale_partials(Path(path)):
        stale.unlink(missing_ok=True)
    start, cpu0 = time.perf_counter(), time.process_time()
    note: dict[str, Any] = {}
    if donor is not None:
        counted: list[int] = []
        try:
            out = make_take_from_donor(spec, donor, path, progress=counted.append)
        except SynthcapError as exc:  # a damaged donor (or the spec's own error, which the full synthesis reports)
            note = {"donor_error": str(exc) if isinstance(exc, TakeFileError) else f"{type(exc).__name__}: {exc}"}
        else:
            _report(("start", spec.name, counted[0]))
            _report(("frames", counted[0]))
            return {"name": spec.name, "path": str(out), "frames": counted[0], "bytes": out.stat().st_size,
                    "seconds": time.perf_counter() - start, "setup_cpu": 0.0, "frames_cpu": time.process_time() - cpu0,
                    "donor": True}
    try:
        synth = TakeSynthesizer(spec)
    except SynthcapError as exc:
        return {"name": spec.name, "motion": spec.motion, "error": f"{type(exc).__name__}: {exc}"}
    cpu1 = time.process_time()
    with synth:
        _report(("start", spec.name, synth.num_frames))
        out = write_take(path, synth, progress=lambda n: _report(("frames", n)))
        frames = synth.num_frames
    return {"name": spec.name, "path": str(out), "frames": frames, "bytes": out.stat().st_size,
            "seconds": time.perf_counter() - start,
            "setup_cpu": cpu1 - cpu0, "frames_cpu": time.process_time() - cpu1, **note}


def _report(message: tuple) -> None:
    if _progress is not None:
        _progress.put(message)


# ---------------------------------------------------------------------- parent side
def take_path(out_dir: Path, spec: TakeSpec) -> Path:
    """The file of take ``spec`` in ``out_dir``: ``<spec.name>.h5``."""
    return out_dir / f"{spec.name}.h5"


def take_changes(path: Path, spec: TakeSpec, cache: dict | None = None) -> tuple[str, ...] | None:
    """Whether the take file ``path`` is what ``spec`` makes now.

    Args:
        path: the take's file (it may be missing).
        spec: the take as planned.
        cache: loaded assets kept over one pass over many takes (:func:`~synthcap.synth.take_inputs.resolve_take_inputs`).

    Returns:
        ``()`` when the file is complete and its recorded input digest equals the digest of
        ``spec``'s inputs as they resolve now (:func:`~synthcap.synth.synthesis.input_record`);
        the :func:`~synthcap.data.provenance.changed_inputs` lines when it is complete but its
        inputs changed (or it records none: an older synthcap made it); None when there is no
        complete file (or the inputs do not resolve: making the take reports why).
    """
    if not is_complete(path):
        return None
    try:
        now = input_record(spec, cache=cache)
    except SynthcapError:
        return None
    stored = take_inputs_of(path)
    if stored is not None and stored["inputs_digest"] == now["inputs_digest"]:
        return ()
    return tuple(changed_inputs(stored, now)) or ("digest",)


def take_is_current(path: Path, spec: TakeSpec) -> bool:
    """True when ``path`` is a complete take made from ``spec``'s current inputs (what a
    rerun of ``synthcap generate`` keeps)."""
    return take_changes(path, spec) == ()


class _Progress:
    """tqdm bars over takes and frames (frames total grows as workers report their takes)."""

    def __init__(self, takes: int, enabled: bool, bar: Any = None, desc: str = ""):
        self.enabled = enabled
        if enabled:
            bar = bar or tqdm
            self.takes = bar(total=takes, desc=f"{desc}takes", unit="take", position=0)
            self.frames = bar(total=0, desc=f"{desc}frames", unit="frame", position=1)

    def handle(self, message: tuple) -> None:
        if not self.enabled:
            return
        if message[0] == "start":
            self.frames.total += message[2]
            self.frames.refresh()
        else:
            self.frames.update(message[1])

    def take_done(self) -> None:
        if self.enabled:
            self.takes.update(1)

    def close(self) -> None:
        if self.enabled:
            self.frames.close()
            self.takes.close()


def generate(
    config: GenerateConfig,
    out_dir: str | Path | None = None,
    workers: int | None = None,
    shard: tuple[int, int] = (0, 1),
    strict: bool = False,
    progress: bool = True,
    bar: Any = None,
    desc: str = "",
    in_process: bool = False,
    imu_from: str | Path | None = None,
) -> GenerateSummary:
    """Make this shard's missing takes of ``config`` (see the module doc).

    Args:
        config: the validated generator config.
        out_dir: the output folder (default ``config.output.dir``); made if missing.
        workers: worker processes (default :func:`default_workers`; at most one per take).
        shard: ``(i, N)``: the takes at index ``k % N == i`` (:func:`~synthcap.synth.
            generate_config.shard_takes`).
        strict: stop at the first take that fails instead of skipping it.
        progress: show tqdm bars over takes and frames.
        bar: the tqdm-like class of the progress bars (default ``tqdm.tqdm``; a Ray worker
            passes Ray's, which its driver draws).
        desc: prefix of the bars' names.
        in_process: make the takes one after the other in this process instead of a pool of
            ``workers`` (for a caller that is itself a one-CPU worker process, e.g. a sweep's
            job: a pool's start-up of a fresh interpreter per worker costs more than a small take).
        imu_from: a folder of donor takes (matched by take name): a take to make that differs
            from its donor only in the IMU settings is made from it (see the module doc); when
            every take to make has a donor they are made in this process (no pool).

    Returns:
        The :class:`GenerateSummary` of the run.

    Raises:
        SynthcapError: with ``strict``, the first take that fails (the run stops); a worker
            process died (rerun to resume).
    """
    start = time.perf_counter()
    out = Path(out_dir if out_dir is not None else config.output.dir)
    out.mkdir(parents=True, exist_ok=True)
    mine = shard_takes(plan_takes(config), shard)
    summary = GenerateSummary(planned=len(mine))
    todo = []
    assets: dict = {}  # each preset / rig / body / plate loaded once for this pass
    for spec in mine:
        changes = take_changes(take_path(out, spec), spec, assets)
        if changes == ():
            summary.skipped.append(spec.name)
            continue
        if changes is not None:
            summary.remade.append((spec.name, changes))
        todo.append(spec)
    donors = _donors(todo, Path(imu_from), summary, assets) if imu_from is not None else {}
    index = TakeIndex(out, {s.name for s in todo})
    bars = _Progress(len(mine), progress, bar, desc)
    for _ in summary.skipped:
        bars.take_done()
    try:
        # takes made from donors cost seconds each: less than a pool's start (an interpreter and torch per worker)
        if todo and (in_process or all(s.name in donors for s in todo)):
            _run_here(todo, donors, out, strict, summary, bars, index)
        elif todo:
            _run_pool(todo, donors, out, workers or default_workers(), strict, summary, bars, index)
    finally:
        bars.close()
        index.rebuild()
    summary.seconds = time.perf_counter() - start
    return summary


def _donors(todo: list[TakeSpec], folder: Path, summary: GenerateSummary, assets: dict) -> dict[str, str]:
    """Take name -> donor file of the ``todo`` takes with a usable donor in ``folder`` (same
    name); the others go to ``summary.no_donor`` with the reason."""
    summary.imu_from = str(folder)
    donors = {}
    for spec in todo:
        donor = take_path(folder, spec)
        try:
            problem = donor_problem(donor, input_record(spec, cache=assets))
        except SynthcapError as exc:  # the take's own inputs do not resolve: making it reports why
            problem = f"{type(exc).__name__}: {exc}"
        if problem is None:
            donors[spec.name] = str(donor)
        else:
            summary.no_donor.append((spec.name, problem))
    return donors


def _run_pool(todo: list[TakeSpec], donors: dict[str, str], out: Path, workers: int, strict: bool,
              summary: GenerateSummary, bars: _Progress, index: "TakeIndex") -> None:
    ctx = mp.get_context("spawn")
    progress_queue = ctx.Queue()
    old_gl = os.environ.get("MUJOCO_GL")
    os.environ["MUJOCO_GL"] = old_gl or "egl"
    pool = ProcessPoolExecutor(min(workers, len(todo)), mp_context=ctx, initializer=_init_worker, initargs=(progress_queue,))
    try:
        pending: dict[Future, TakeSpec] = {pool.submit(make_take, s.to_dict(), str(take_path(out, s)), donors.get(s.name)): s
                                           for s in todo}
        while pending:
            done, _ = wait(pending, timeout=0.1, return_when=FIRST_COMPLETED)
            _drain(progress_queue, bars)
            for fut in done:
                spec = pending.pop(fut)
                try:
                    result = fut.result()
                except BrokenProcessPool:
                    raise SynthcapError(f"a worker process died (killed?) while making take {spec.name}; its "
                                        "partial file is not valid, rerun the same command to resume") from None
                _record(result, spec, strict, summary, index)
                bars.take_done()
        _drain(progress_queue, bars)
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        if old_gl is None:
            os.environ.pop("MUJOCO_GL", None)


class _Direct:
    """A stand-in for the workers' progress queue that feeds the bars at once (``in_process``)."""

    def __init__(self, bars: _Progress):
        self.bars = bars

    def put(self, message: tuple) -> None:
        self.bars.handle(message)


def _run_here(todo: list[TakeSpec], donors: dict[str, str], out: Path, strict: bool, summary: GenerateSummary,
              bars: _Progress, index: "TakeIndex") -> None:
    global _progress
    old, _progress = _progress, _Direct(bars)
    try:
        for spec in todo:
            _record(make_take(spec.to_dict(), str(take_path(out, spec)), donors.get(spec.name)), spec, strict, summary,
                    index)
            bars.take_done()
    finally:
        _progress = old


def _drain(progress_queue: Any, bars: _Progress) -> None:
    while True:
        try:
            bars.handle(progress_queue.get_nowait())
        except queue.Empty:
            return


def _record(result: dict[str, Any], spec: TakeSpec, strict: bool, summary: GenerateSummary, index: "TakeIndex") -> None:
    if "error" in result:
        if strict:
            raise SynthcapError(f"take {spec.name} (motion {spec.motion}): {result['error']} (--strict)")
        summary.failed.append((spec.name, spec.motion, result["error"]))
        index.fail(spec.name, spec.motion, result["error"])
        print(f"synthcap generate: warning: skipped take {spec.name} (motion {spec.motion}): {result['error']}",
              file=sys.stderr)
        return
    index.add(Path(result["path"]))
    summary.written.append(result["name"])
    if result.get("donor"):
        summary.reused.append(result["name"])
    if "donor_error" in result:
        summary.no_donor.append((result["name"], result["donor_error"]))
    summary.frames += result["frames"]
    summary.bytes += result["bytes"]
    summary.setup_cpu += result["setup_cpu"]
    summary.frames_cpu += result["frames_cpu"]


# ---------------------------------------------------------------------- the index
def index_entry(path: Path) -> dict[str, Any]:
    """The index record of the complete take file ``path``: ``file``, ``name``, ``frames``,
    ``views``, ``fps`` (Hz), ``motion``, ``motion_type``, ``subject``, ``seed``, ``bytes``,
    ``semantic_channels``."""
    with h5py.File(path, "r") as f:
        a = f.attrs
        spec = json.loads(a["spec"])
        return {
            "file": path.name, "name": str(a["name"]), "frames": int(a["num_frames"]), "views": int(a["num_views"]),
            "fps": float(a["fps"]), "motion": spec["motion"] if spec else "", "motion_type": str(a["motion_type"]),
            "subject": str(a["subject"]), "seed": int(a["seed"]), "bytes": path.stat().st_size,
            "semantic_channels": json.loads(a["semantic_channels"]),
        }  # fmt: skip


def index_entries(out_dir: Path) -> list[dict[str, Any]]:
    """One record per complete take file in ``out_dir`` (incomplete and temporary files are left out)."""
    return [index_entry(path) for path in sorted(out_dir.glob("*.h5")) if is_complete(path)]


def write_index(out_dir: str | Path, failed: list[dict[str, str]] | None = None,
                entries: list[dict[str, Any]] | None = None) -> Path:
    """Write ``index.json`` of ``out_dir`` atomically (temporary file + rename): ``entries``
    (default: rebuilt from the complete take files there) and the ``failed`` take records."""
    out_dir = Path(out_dir)
    path = out_dir / INDEX_FILE
    entries = index_entries(out_dir) if entries is None else entries
    data = {"format": "synthcap-index", "version": INDEX_VERSION, "takes": entries,
            "frames": sum(e["frames"] for e in entries), "failed": failed or []}
    return write_text_atomic(path, json.dumps(data, indent=1))


class TakeIndex:
    """``index.json`` of an output folder, kept current while a run makes its takes.

    Args:
        out_dir: the output folder.
        todo: names of the takes this run makes: their failure records of an earlier run are
            dropped (made again, they fail again or succeed); other failures (other shards)
            are kept while their take file is missing.
    """

    def __init__(self, out_dir: Path, todo: set[str]):
        self.out_dir = out_dir
        self.entries = {e["file"]: e for e in index_entries(out_dir)}
        self.failed = {r["name"]: r for r in _previous_failures(out_dir / INDEX_FILE)
                       if r["name"] not in todo and not (out_dir / f"{r['name']}.h5").exists()}
        self.write()

    def add(self, path: Path) -> None:
        """Record the complete take file ``path`` and rewrite the index."""
        self.entries[path.name] = index_entry(path)
        self.failed.pop(path.stem, None)
        self.write()

    def fail(self, name: str, motion: str, error: str) -> None:
        """Record take ``name`` (motion source ``motion``) as not made, with its ``error`` message,
        and rewrite the index."""
        self.failed[name] = {"name": name, "motion": motion, "error": error}
        self.write()

    def write(self) -> None:
        """Write ``index.json`` atomically from the records held (no rescan of the folder)."""
        write_index(self.out_dir, [self.failed[k] for k in sorted(self.failed)],
                    [self.entries[k] for k in sorted(self.entries)])

    def rebuild(self) -> None:
        """Rewrite the index from the take files on disk (other shards' takes included)."""
        self.entries = {e["file"]: e for e in index_entries(self.out_dir)}
        self.write()


def _previous_failures(path: Path) -> list[dict[str, str]]:
    """The ``failed`` records of an existing index (none if it is missing or unreadable)."""
    try:
        records = json.loads(path.read_text()).get("failed", [])
    except (OSError, ValueError, AttributeError):
        return []
    keys = ("name", "motion", "error")
    return [r for r in records if isinstance(r, dict) and all(isinstance(r.get(k), str) for k in keys)]
