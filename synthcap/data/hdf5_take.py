"""One take per HDF5 file: :func:`write_take` (atomic), :func:`open_take` (lazy), :func:`read_take`.

The schema (version :data:`SCHEMA_VERSION`) is documented in ``docs/dataset.md``; in short:

- root attributes: ``format = "synthcap-take"``, ``schema_version``, ``name``, ``source``,
  ``fps``, ``num_frames``, ``num_views``, ``motion_type``, ``subject``, JSON strings
  ``cameras``, ``imu_names``, ``semantic_channels``, ``segment_names``, ``attrs`` (the
  provenance: the full TakeSpec and seed of a synthetic take), ``spec`` and ``seed``, and
  ``complete`` (True, set last, after every dataset is flushed); a synthetic take also has
  ``inputs`` (JSON: the resolved tables of every asset it was made with) and
  ``inputs_digest`` (their sha256, :mod:`synthcap.data.provenance`);
- ``mattes (T, V, H, W)`` uint8 = round(255 matte); ``semantic (T, V, C, H, W)`` uint8 =
  round(255 value) (optional); ``rgb (T, V, H, W, 3)`` uint8 and ``labels (T, V, H, W)`` uint8
  (optional); ``pvh (T, 1 + C, X, Y, Z)`` float16 and ``pvh_centres (T, 3)`` float64 (optional);
- ``joints (T, 21, 3)`` float64 TC21 world joints (m, NaN where the rig lacks one);
  ``joint_orientations (T, 21, 4)`` float64 wxyz TC21 joint frames (optional: TotalCapture
  takes store their Vicon frames, which their IMU calibration refers to);
- ``imu/orientation (T, S, 4)``, ``imu/acceleration``, ``imu/gyro``, ``imu/magnetometer``
  ``(T, S, 3)`` float32, ``imu/valid (T, S)`` bool; ``imu/calibration_ref``,
  ``imu/calibration_bone (S, 4)`` float64 (absent when the take has no calibration);
- ``performer/`` (synthetic takes): the performer's motion as the synthesizer made it
  (:attr:`~synthcap.data.sample.TakeInfo.performer`): ``root_positions (T, 3)`` float64 m,
  ``rotations (T, J, 4)`` float64 local wxyz, ``offsets (J, 3)`` float64 m, ``parents (J,)``
  int64, ``is_end_site (J,)`` bool; attributes ``names`` (JSON), ``fps``, ``name``.

Image datasets are chunked one frame and one view per chunk and gzip-compressed (level 1), so
random access reads one small chunk; the writer compresses the chunks itself
(:mod:`synthcap.data.sparse_deflate`: the gzip filter's zlib format, less work on empty rows)
and stores them with ``write_direct_chunk``, so any HDF5 reader decodes them as usual.

Safety: a file is written as ``<name>.h5.<pid>.partial`` and renamed to ``<name>.h5`` only
after ``complete`` is set and the file is closed. :func:`open_take` refuses a file without
``complete = True`` or with a ``.partial`` name (a :class:`TakeFileError` saying so).

A damaged file (truncated, bytes changed, a dataset or attribute missing, of the wrong type
or shape, a JSON attribute that does not parse, a camera that is not one) raises
:class:`TakeFileError` naming the file and what is wrong, also when a lazily read frame turns
out to be unreadable; never h5py's or json's own error.
"""

from __future__ import annotations

import json
import os
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

import cv2
import h5py
import numpy as np

from synthcap.cameras.model import Camera
from synthcap.data.provenance import canonical_json
from synthcap.data.sample import Sample, Take, TakeInfo
from synthcap.data.sparse_deflate import compress_rows
from synthcap.errors import ConfigError, InputFormatError, MotionFormatError
from synthcap.hdf5_input import check_global_heaps
from synthcap.imu.readings import ImuCalibration
from synthcap.motion.joint_sets import TC21
from synthcap.motion.skeleton import Motion, Skeleton
from synthcap.vision.voxel_grid import DEFAULT_RESOLUTION, DEFAULT_SIZE, grid_record

FORMAT = "synthcap-take"
SCHEMA_VERSION = 1
PARTIAL_SUFFIX = ".partial"
TAKE_SUFFIX = ".h5"
INDEX_FILE = "index.json"  # a generated folder's list of takes (synthcap.synth.generate writes it)
MATTE_SCALE = 1.0 / 255.0
COMPRESSION = {"compression": "gzip", "compression_opts": 1}
IMU_FIELDS = ("orientation", "acceleration", "gyro", "magnetometer", "valid")
# Per-frame image arrays: name -> (dtype on disk, scale to the in-memory float, or None if stored as is).
IMAGE_ARRAYS: dict[str, tuple[np.dtype, float | None]] = {
    "mattes": (np.dtype(np.uint8), MATTE_SCALE),
    "semantic": (np.dtype(np.uint8), MATTE_SCALE),
    "rgb": (np.dtype(np.uint8), None),
    "labels": (np.dtype(np.uint8), None),
}
CAMERA_FIELDS = ("name", "fx", "fy", "cx", "cy", "k1", "R", "t", "width", "height")
PERFORMER_GROUP = "performer"
INPUTS_KEY = "inputs"  # the input tables: a root attribute of their own, left out of ``attrs``


class TakeFileError(InputFormatError):
    """A take file is incomplete, of another format or schema version, or malformed."""


# What h5py, numpy and json raise on damaged data or a value of the wrong kind.
_DAMAGE = (OSError, KeyError, ValueError, TypeError, IndexError, AttributeError, RuntimeError)


def _damaged(path: Path, exc: BaseException, what: str = "take file") -> TakeFileError:
    return TakeFileError(f"damaged or malformed {what} ({type(exc).__name__}: {exc})", path)


# ---------------------------------------------------------------------- cameras as JSON
def camera_to_dict(cam: Camera) -> dict[str, Any]:
    """The JSON table of camera ``cam`` (``CAMERA_FIELDS``; ``R`` and ``t`` as nested lists)."""
    return {f: (getattr(cam, f).tolist() if f in ("R", "t") else getattr(cam, f)) for f in CAMERA_FIELDS}


def camera_from_dict(d: dict[str, Any]) -> Camera:
    """The :class:`Camera` of table ``d`` (a :func:`camera_to_dict`); KeyError for a missing
    field, ValueError for a value the camera rejects (the reader turns both into TakeFileError)."""
    return Camera(**{f: (np.asarray(d[f], np.float64) if f in ("R", "t") else d[f]) for f in CAMERA_FIELDS})


# ---------------------------------------------------------------------- writing
def partial_path(path: Path) -> Path:
    """The temporary file this process writes ``path`` into: ``<name>.<pid>.partial`` beside it."""
    return path.with_name(f"{path.name}.{os.getpid()}{PARTIAL_SUFFIX}")


def stale_partials(path: Path) -> list[Path]:
    """Temporary files of earlier (interrupted) writes of ``path``."""
    return sorted(path.parent.glob(f"{path.name}.*{PARTIAL_SUFFIX}"))


def _json(value: Any) -> str:
    return json.dumps(value, sort_keys=True)


class TakeWriter:
    """Writes one take frame by frame into a temporary file; :meth:`commit` makes it valid.

    ``shapes``: the per-frame image arrays to create, name -> per-frame shape (e.g.
    ``{"mattes": (V, H, W)}``). Leaving the context without :meth:`commit` (an exception,
    Ctrl-C) deletes the temporary file.
    """

    def __init__(self, path: str | Path, info: TakeInfo, num_frames: int, shapes: dict[str, tuple[int, ...]],
                 extra: dict[str, tuple[tuple[int, ...], np.dtype]] | None = None):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = partial_path(self.path)
        self.num_frames = num_frames
        self.file = h5py.File(self.tmp, "w")
        self._write_attrs(info, num_frames)
        self.datasets: dict[str, h5py.Dataset] = {}
        for name, shape in shapes.items():
            dtype, _ = IMAGE_ARRAYS[name]
            chunk = (1, 1) + tuple(shape[1:])
            layout = {"chunks": chunk, **COMPRESSION} if min(shape, default=1) > 0 else {}  # a take with no views
            self.datasets[name] = self.file.create_dataset(name, (num_frames,) + tuple(shape), dtype, **layout)
            if name in ("mattes", "semantic"):
                self.datasets[name].attrs["scale"] = MATTE_SCALE
        for name, (shape, dtype) in (extra or {}).items():
            self.datasets[name] = self.file.create_dataset(name, (num_frames,) + tuple(shape), dtype,
                                                           chunks=(1,) + tuple(shape), **COMPRESSION)

    def _write_attrs(self, info: TakeInfo, num_frames: int) -> None:
        a = self.file.attrs
        a["format"] = FORMAT
        a["schema_version"] = SCHEMA_VERSION
        a["complete"] = False
        a["name"] = info.name
        a["source"] = info.source
        a["fps"] = float(info.fps)
        a["num_frames"] = int(num_frames)
        a["num_views"] = info.num_views
        a["motion_type"] = info.motion_type
        a["subject"] = info.subject
        a["cameras"] = _json([camera_to_dict(c) for c in info.cameras])
        a["imu_names"] = _json(list(info.imu_names))
        a["semantic_channels"] = _json(list(info.semantic_channels))
        a["segment_names"] = _json(list(info.attrs.get("segment_names", ())))
        a["attrs"] = _json({k: v for k, v in info.attrs.items() if k != INPUTS_KEY})
        a["spec"] = _json(info.attrs.get("spec"))
        a["seed"] = int(info.attrs.get("seed", -1))
        if INPUTS_KEY in info.attrs:
            a[INPUTS_KEY] = canonical_json(info.attrs[INPUTS_KEY])
            a["inputs_digest"] = str(info.attrs["inputs_digest"])
        if info.performer is not None:
            _write_performer(self.file.create_group(PERFORMER_GROUP), info.performer)
        if info.imu_calibration is not None:
            g = self.file.require_group("imu")
            g.create_dataset("calibration_ref", data=np.asarray(info.imu_calibration.ref, np.float64))
            g.create_dataset("calibration_bone", data=np.asarray(info.imu_calibration.bone, np.float64))

    def write_frame(self, t: int, **arrays: np.ndarray | None) -> None:
        """Store frame ``t`` of the image arrays given (floats in [0, 1] are quantised x255)."""
        for name, value in arrays.items():
            if value is None or not np.size(value):  # (a take with no views has nothing per view)
                continue
            ds = self.datasets[name]
            if name in ("mattes", "semantic"):
                value = quantise(value)
            value = np.ascontiguousarray(value, IMAGE_ARRAYS[name][0])
            if value.shape != ds.shape[1:] or not 0 <= t < self.num_frames:
                raise ConfigError(f"TakeWriter: frame {t} of {name} has shape {value.shape}; the take has "
                                  f"{self.num_frames} frames of shape {ds.shape[1:]}")
            # One chunk per view, compressed here (sparse_deflate: the gzip filter's format,
            # less work on the empty rows of mattes and semantic channels than HDF5's own).
            row_bytes = int(np.prod(value.shape[-1 - (name == "rgb") :]))
            for v in range(value.shape[0]):
                chunk = compress_rows(value[v], row_bytes, COMPRESSION["compression_opts"])
                ds.id.write_direct_chunk((t, v) + (0,) * (value.ndim - 1), chunk)

    def write_arrays(self, joints: np.ndarray, imu: dict[str, np.ndarray], joint_orientations: np.ndarray | None = None) -> None:
        """Store the whole take's per-frame truth and IMU readings (call once).

        Args:
            joints: ``(T, 21, 3)`` TC21 world joint positions (m), stored float64.
            imu: one array per ``IMU_FIELDS`` name: ``orientation (T, S, 4)`` wxyz,
                ``acceleration`` / ``gyro`` / ``magnetometer (T, S, 3)`` (stored float32) and
                ``valid (T, S)`` (stored bool), as :class:`~synthcap.data.sample.Take` holds them.
            joint_orientations: ``(T, 21, 4)`` wxyz TC21 world joint frames, when the source
                has them (stored float64); None: left out.
        """
        self.file.create_dataset("joints", data=np.asarray(joints, np.float64), **COMPRESSION)
        if joint_orientations is not None:
            self.file.create_dataset("joint_orientations", data=np.asarray(joint_orientations, np.float64), **COMPRESSION)
        g = self.file.require_group("imu")
        for name in IMU_FIELDS:
            dtype = np.bool_ if name == "valid" else np.float32
            g.create_dataset(name, data=np.asarray(imu[name], dtype), **COMPRESSION)

    def commit(self) -> Path:
        """Flush, mark complete, close and rename into place; returns the final path."""
        self.file.flush()
        self.file.attrs["complete"] = True
        self.file.close()
        os.replace(self.tmp, self.path)
        return self.path

    def abort(self) -> None:
        """Close and delete the temporary file (nothing is left at ``path``)."""
        if self.file.id.valid:
            self.file.close()
        self.tmp.unlink(missing_ok=True)

    def __enter__(self) -> "TakeWriter":
        return self

    def __exit__(self, exc_type, *exc: object) -> None:
        if exc_type is not None or self.tmp.exists():
            self.abort()


def _write_performer(g: h5py.Group, motion: Motion) -> None:
    """The performer's motion into group ``g`` (float64 as is: reads back bit-identical)."""
    sk = motion.skeleton
    g.attrs["names"] = _json(list(sk.names))
    g.attrs["fps"] = float(motion.fps)
    g.attrs["name"] = str(motion.name)
    g.create_dataset("parents", data=np.asarray(sk.parents, np.int64))
    g.create_dataset("offsets", data=np.asarray(sk.offsets, np.float64))
    g.create_dataset("is_end_site", data=np.asarray(sk.is_end_site, np.bool_))
    g.create_dataset("root_positions", data=np.asarray(motion.root_positions, np.float64), **COMPRESSION)
    g.create_dataset("rotations", data=np.asarray(motion.rotations, np.float64), **COMPRESSION)


def _read_performer(f: h5py.File, path: Path) -> Motion | None:
    """The stored performer's motion (None when the take has none); TakeFileError when malformed."""
    if PERFORMER_GROUP not in f:
        return None
    g = f[PERFORMER_GROUP]
    try:
        skeleton = Skeleton(tuple(json.loads(g.attrs["names"])), g["parents"][()], g["offsets"][()],
                            g["is_end_site"][()])
        motion = Motion(skeleton, g["root_positions"][()], g["rotations"][()], float(g.attrs["fps"]),
                        str(g.attrs["name"]))
    except MotionFormatError as exc:
        raise TakeFileError(f"group {PERFORMER_GROUP}: {exc}", path) from None
    if motion.num_frames != int(f.attrs["num_frames"]):
        raise TakeFileError(f"group {PERFORMER_GROUP} has {motion.num_frames} frames, the take "
                            f"{int(f.attrs['num_frames'])}", path)
    return motion


def quantise(value: np.ndarray) -> np.ndarray:
    """``value`` (floats in [0, 1], any shape) -> uint8 ``round(255 x)`` of the same shape
    (half to even, like ``np.rint``; clipped to [0, 1])."""
    v = np.asarray(value, np.float32)
    flat = v.reshape(v.shape[0] if v.ndim > 1 else 1, -1)
    # One pass: cv2 scales and saturates to 0..255 with round-half-even (the same bytes as
    # clip, x 255, rint, astype; 3-5x faster than numpy, which needs a float temporary per step).
    return cv2.multiply(flat, 255.0, dtype=cv2.CV_8U).reshape(v.shape)


def _shapes_of(sample: Sample) -> dict[str, tuple[int, ...]]:
    shapes = {"mattes": sample.mattes.shape}
    for name in ("semantic", "rgb", "labels"):
        value = getattr(sample, name)
        if value is not None:
            shapes[name] = value.shape
    return shapes


def write_take(path: str | Path, take, progress=None) -> Path:
    """Write a take to ``path`` atomically (a ``.partial`` file renamed when complete).

    Args:
        path: the ``.h5`` file to write.
        take: a :class:`Take` or anything with its per-frame interface, e.g. a
            :class:`~synthcap.synth.synthesis.TakeSynthesizer` (frames streamed one by one).
        progress: optional callable called with the number of frames just written (1 per frame).

    Returns:
        The final path.

    Raises:
        ConfigError: a frame's arrays do not have the take's shapes.
    """
    path = Path(path)
    if hasattr(take, "stream_samples"):  # each frame is written before the next is made
        frames: Iterable[Sample] = take.stream_samples()
    elif hasattr(take, "samples"):
        frames = take.samples()
    else:
        frames = (take.sample(t) for t in range(take.num_frames))
    frames = iter(frames)
    first = next(frames)
    if hasattr(take, "imu_arrays"):
        imu, joints = take.imu_arrays(), take.joints
    else:
        imu = {n: getattr(take, f"imu_{n}") for n in IMU_FIELDS}
        joints = take.joints
    hull = getattr(take, "pvh_grid", None) is not None
    extra = {}
    if hull:
        volume, _ = take.pvh(first)
        extra = {"pvh": (volume.shape, np.dtype(np.float16)), "pvh_centres": ((3,), np.dtype(np.float64))}
    with TakeWriter(path, first.take, take.num_frames, _shapes_of(first), extra) as writer:
        if hull:
            grid = take.pvh_grid
            writer.datasets["pvh"].attrs["grid"] = _json(grid_record(grid))
        for sample in _chain(first, frames):
            writer.write_frame(sample.index, mattes=sample.mattes, semantic=sample.semantic, rgb=sample.rgb,
                               labels=sample.labels)
            if hull:
                volume, centre = take.pvh(sample)
                writer.datasets["pvh"][sample.index] = volume.astype(np.float16)
                writer.datasets["pvh_centres"][sample.index] = centre
            if progress is not None:
                progress(1)
        frames = getattr(take, "joint_orientations", None)
        writer.write_arrays(np.asarray(joints), {k: np.asarray(v) for k, v in imu.items()},
                            None if frames is None else np.asarray(frames))
        return writer.commit()


# Root datasets a take copy takes from its donor as stored (its compressed chunks as they are).
COPIED_ARRAYS = (*IMAGE_ARRAYS, "pvh", "pvh_centres")
_DONOR_GROUPS = ("joints", "joint_orientations", "imu", PERFORMER_GROUP)  # rewritten from the donor's values


def write_take_copy(donor: str | Path, path: str | Path, info: TakeInfo, imu: dict[str, np.ndarray]) -> Path:
    """Write a take atomically that is the ``donor`` take file but for its attributes and IMUs.

    The per-frame image arrays (:data:`COPIED_ARRAYS`: mattes, semantic, rgb, labels, pvh,
    pvh_centres) are copied chunk by chunk as stored (each chunk's deflate stream checked:
    it must inflate to a whole chunk), with their attributes; joints and joint orientations
    are rewritten from the donor's values; the root attributes, the performer group and the
    IMU calibration come from ``info``, the ``imu/*`` arrays from ``imu``. A take written so
    equals, dataset by dataset and attribute by attribute, the take :func:`write_take` writes
    from the same image data, ``info`` and ``imu``.

    Args:
        donor: a complete take file.
        path: the ``.h5`` file to write (a ``.partial`` file renamed when complete).
        info: the new take's :class:`~synthcap.data.sample.TakeInfo` (its views must be the donor's).
        imu: the new IMU arrays, as :meth:`TakeWriter.write_arrays` takes them.

    Returns:
        The final path.

    Raises:
        TakeFileError: the donor is not a complete take file, is damaged (a chunk that does
            not inflate, a chunk missing), holds a dataset a copy does not know, or is laid
            out otherwise than this writer lays a take out; nothing is left at ``path``.
    """
    donor = Path(donor)
    check_take_file(donor)
    with h5py.File(donor, "r") as src:
        try:
            unknown = sorted(set(src) - set(COPIED_ARRAYS) - set(_DONOR_GROUPS))
            num_frames, num_views = int(src.attrs["num_frames"]), int(src.attrs["num_views"])
            joints = src["joints"][()]
            frames = src["joint_orientations"][()] if "joint_orientations" in src else None
        except _DAMAGE as exc:
            raise _damaged(donor, exc) from None
        if unknown:
            raise TakeFileError(f"holds {', '.join(unknown)}, which a take copy does not know", donor)
        if num_views != info.num_views:
            raise TakeFileError(f"has {num_views} views, the take to write {info.num_views}", donor)
        shapes = {n: src[n].shape[1:] for n in IMAGE_ARRAYS if n in src}
        extra = {n: (src[n].shape[1:], src[n].dtype) for n in ("pvh", "pvh_centres") if n in src}
        with TakeWriter(path, info, num_frames, shapes, extra) as writer:
            for name, ds in writer.datasets.items():
                _copy_chunks(src[name], ds, donor)
                for key, value in src[name].attrs.items():
                    ds.attrs[key] = value
            writer.write_arrays(joints, imu, frames)
            return writer.commit()


def _copy_chunks(src: h5py.Dataset, dst: h5py.Dataset, donor: Path) -> None:
    """Copy every stored chunk of ``src`` into ``dst`` (same shape and layout) without
    re-encoding it; TakeFileError naming ``donor`` unless each one inflates to a whole chunk."""
    where = f"dataset {src.name}"
    if src.shape != dst.shape or src.dtype != dst.dtype:
        raise TakeFileError(f"{where} is {src.shape} {src.dtype}, the take to write has {dst.shape} {dst.dtype}", donor)
    if dst.chunks is None:  # a take with no views: nothing stored
        return
    layout = lambda d: (d.chunks, d.compression, d.compression_opts, d.shuffle, d.fletcher32, d.scaleoffset)  # noqa: E731
    if layout(src) != layout(dst):
        raise TakeFileError(f"{where} is laid out as {layout(src)} (chunks, filters), this writer as {layout(dst)}", donor)
    chunk_bytes = int(np.prod(dst.chunks)) * dst.dtype.itemsize
    expected = int(np.prod([-(-n // c) for n, c in zip(dst.shape, dst.chunks)]))
    try:
        count = src.id.get_num_chunks()
        if count != expected:
            raise TakeFileError(f"{where} stores {count} chunks of {expected}", donor)
        for i in range(count):
            offset = src.id.get_chunk_info(i).chunk_offset
            mask, data = src.id.read_direct_chunk(offset)
            if mask != 0 or len(zlib.decompress(data)) != chunk_bytes:
                raise TakeFileError(f"{where}: the chunk at {offset} does not inflate to {chunk_bytes} bytes", donor)
            dst.id.write_direct_chunk(offset, data)
    except TakeFileError:
        raise
    except zlib.error as exc:
        raise TakeFileError(f"{where}: a chunk does not inflate ({exc})", donor) from None
    except (OSError, ValueError, RuntimeError) as exc:
        raise _damaged(donor, exc, f"{where} of take file") from None


def _chain(first: Sample, rest: Iterator[Sample]) -> Iterator[Sample]:
    yield first
    yield from rest


# ---------------------------------------------------------------------- reading
class ScaledArray:
    """A lazily read uint8 dataset presented as float32 ``value * scale`` (indexing reads)."""

    def __init__(self, dataset: h5py.Dataset, scale: float, path: Path | None = None):
        self.dataset = dataset
        self.scale = np.float32(scale)
        self.path = Path(dataset.file.filename) if path is None else path

    @property
    def shape(self) -> tuple[int, ...]:
        """The dataset's shape."""
        return self.dataset.shape

    @property
    def dtype(self) -> np.dtype:
        """float32, the dtype indexing returns."""
        return np.dtype(np.float32)

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, index) -> np.ndarray:
        return self.stored(index).astype(np.float32) * self.scale

    def stored(self, index) -> np.ndarray:
        """The uint8 bytes at ``index`` as stored (value = byte x :attr:`scale`), unconverted."""
        try:
            return self.dataset[index]
        except OSError as exc:  # a damaged chunk: h5py reads lazily, so this shows only now
            raise _damaged(self.path, exc, f"dataset {self.dataset.name}") from None

    def __array__(self, dtype=None, copy=None) -> np.ndarray:
        out = self[()]
        return out if dtype is None else out.astype(dtype)


@dataclass(frozen=True)
class OpenTake(Take):
    """A :class:`Take` whose image arrays are read lazily from its open HDF5 ``file`` (:meth:`close`)."""

    file: h5py.File | None = None

    def close(self) -> None:
        """Close the take's HDF5 file (safe to call twice); its lazy arrays are unreadable after."""
        if self.file is not None and self.file.id.valid:
            self.file.close()

    def __enter__(self) -> "OpenTake":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def is_complete(path: str | Path) -> bool:
    """True if ``path`` is a complete take file of this format (never raises)."""
    try:
        check_take_file(path)
        return True
    except (TakeFileError, OSError):
        return False


def check_take_file(path: str | Path) -> None:
    """Raise :class:`TakeFileError` unless ``path`` is a complete take file of a known schema."""
    path = Path(path)
    if path.name.endswith(PARTIAL_SUFFIX):
        raise TakeFileError("a temporary file of an unfinished write, not a take (rerun the generator)", path)
    if not path.exists():
        raise TakeFileError("no such take file", path)
    try:
        check_global_heaps(path)
    except InputFormatError as exc:
        raise TakeFileError(exc.message, path) from None
    try:
        with h5py.File(path, "r") as f:
            _check_attrs(f, path)
    except OSError as exc:
        raise TakeFileError(f"not a readable HDF5 file ({exc})", path) from None


def _check_attrs(f: h5py.File, path: Path) -> None:
    try:
        fmt, version, complete = (f.attrs.get(k, d) for k, d in (("format", None), ("schema_version", -1),
                                                                  ("complete", False)))
    except _DAMAGE as exc:
        raise _damaged(path, exc) from None
    if not isinstance(fmt, str) or fmt != FORMAT:
        raise TakeFileError(f"not a synthcap take file (attribute format={fmt!r}, expected {FORMAT!r})", path)
    if not isinstance(version, (int, np.integer)) or isinstance(version, (bool, np.bool_)):
        raise TakeFileError(f"attribute schema_version must be an integer, got {version!r}", path)
    if version != SCHEMA_VERSION:
        raise TakeFileError(f"schema_version {version} is not supported (this synthcap reads {SCHEMA_VERSION})", path)
    if not (isinstance(complete, (bool, np.bool_)) and complete):
        raise TakeFileError("incomplete take (its writer was interrupted; attribute complete is not set): rerun the generator", path)


def _info(f: h5py.File) -> TakeInfo:
    a = f.attrs
    calib = None
    if "imu" in f and "calibration_ref" in f["imu"]:
        ref, bone = (np.asarray(f[f"imu/calibration_{k}"][()], np.float64) for k in ("ref", "bone"))
        if ref.shape != bone.shape or ref.ndim != 2 or ref.shape[1] != 4:
            raise TakeFileError(f"imu/calibration_ref {ref.shape} and _bone {bone.shape} must both be (S, 4)",
                                Path(f.filename))
        calib = ImuCalibration(ref, bone)
    attrs = json.loads(a["attrs"])
    if INPUTS_KEY in a:
        attrs[INPUTS_KEY] = json.loads(a[INPUTS_KEY])
    return TakeInfo(
        name=str(a["name"]),
        source=str(a["source"]),
        fps=float(a["fps"]),
        cameras=tuple(camera_from_dict(d) for d in json.loads(a["cameras"])),
        imu_names=tuple(json.loads(a["imu_names"])),
        imu_calibration=calib,
        semantic_channels=tuple(json.loads(a["semantic_channels"])),
        motion_type=str(a["motion_type"]),
        subject=str(a["subject"]),
        attrs=attrs,
        performer=_read_performer(f, Path(f.filename)),
    )


def _take_from_file(f: h5py.File, path: Path, lazy: bool) -> Take:
    _check_attrs(f, path)
    try:
        return _read_checked(f, path, lazy)
    except TakeFileError:
        raise
    except _DAMAGE as exc:
        raise _damaged(path, exc) from None


def _expected_shapes(info: TakeInfo, num_frames: int) -> dict[str, tuple[int, ...]]:
    """Shapes every dataset must have (image sizes from the first camera; ``-1``: any)."""
    t, v, s = num_frames, info.num_views, len(info.imu_names)
    h, w = (info.cameras[0].height, info.cameras[0].width) if info.cameras else (-1, -1)
    shapes = {"mattes": (t, v, h, w), "semantic": (t, v, len(info.semantic_channels), h, w), "rgb": (t, v, h, w, 3),
              "labels": (t, v, h, w), "joints": (t, len(TC21), 3), "imu/valid": (t, s)}
    shapes.update({f"imu/{n}": (t, s, 4 if n == "orientation" else 3) for n in IMU_FIELDS if n != "valid"})
    return shapes


def _check_shapes(f: h5py.File, path: Path, info: TakeInfo, num_frames: int) -> None:
    for name, shape in _expected_shapes(info, num_frames).items():
        if name not in f:
            if name in IMAGE_ARRAYS and name != "mattes":
                continue
            raise TakeFileError(f"dataset {name} is missing", path)
        got = f[name].shape if isinstance(f[name], h5py.Dataset) else None
        if got is None or len(got) != len(shape) or any(e not in (-1, g) for e, g in zip(shape, got)):
            raise TakeFileError(f"dataset {name} has shape {got}, expected {shape} (-1: any)", path)


def _read_checked(f: h5py.File, path: Path, lazy: bool) -> Take:
    info = _info(f)
    num_frames, num_views = int(f.attrs["num_frames"]), int(f.attrs["num_views"])
    if num_frames < 1 or num_views != len(info.cameras) or not (np.isfinite(info.fps) and info.fps > 0):
        raise TakeFileError(f"attributes num_frames={num_frames}, num_views={num_views}, fps={info.fps} do not fit "
                            f"the {len(info.cameras)} cameras", path)
    _check_shapes(f, path, info, num_frames)
    images: dict[str, Any] = {}
    for name, (_, scale) in IMAGE_ARRAYS.items():
        if name not in f:
            images[name] = None
        elif lazy:
            images[name] = f[name] if scale is None else ScaledArray(f[name], scale, path)
        else:
            data = f[name][()]
            images[name] = data if scale is None else data.astype(np.float32) * np.float32(scale)
    imu = {n: f[f"imu/{n}"][()] for n in IMU_FIELDS}
    joints = f["joints"][()]
    extra = {"file": f} if lazy else {}
    frames = f["joint_orientations"][()] if "joint_orientations" in f else None
    return (OpenTake if lazy else Take)(info=info, **extra, joints=joints, imu_orientation=imu["orientation"], imu_acceleration=imu["acceleration"],
               imu_gyro=imu["gyro"], imu_magnetometer=imu["magnetometer"], imu_valid=imu["valid"],
               joint_orientations=frames, **images)


def open_take(path: str | Path) -> OpenTake:
    """Open a take file lazily: image arrays read on indexing, the file kept open (``close()`` / ``with``).

    Args:
        path: the take file (``.h5``).

    Returns:
        An :class:`OpenTake`: mattes / semantic as float32 ``[0, 1]`` :class:`ScaledArray`,
        rgb / labels as the uint8 h5py datasets; joints, IMU arrays and joint orientations read
        into memory.

    Raises:
        TakeFileError: the file is a temporary ``.partial`` file, incomplete, of another
            format or schema version, or malformed.
    """
    path = Path(path)
    check_take_file(path)
    f = h5py.File(path, "r")
    try:
        return _take_from_file(f, path, lazy=True)
    except Exception:
        f.close()
        raise


def read_take(path: str | Path) -> Take:
    """Read a whole take file into memory.

    Args:
        path: the take file.

    Returns:
        The :class:`Take` (images float32 in [0, 1] for mattes / semantic, as :func:`open_take`).

    Raises:
        TakeFileError: as :func:`open_take`.
    """
    path = Path(path)
    check_take_file(path)
    with h5py.File(path, "r") as f:
        return _take_from_file(f, path, lazy=False)


def stored_grid(f: h5py.File) -> dict[str, list] | None:
    """The :func:`~synthcap.vision.voxel_grid.grid_record` of the stored PVH of the open take
    file ``f`` (None without one; the default 30^3 over 2 m for files written before grids
    were recorded)."""
    if "pvh" not in f:
        return None
    if "grid" not in f["pvh"].attrs:
        return {"resolution": [DEFAULT_RESOLUTION] * 3, "size": [DEFAULT_SIZE] * 3}
    return json.loads(f["pvh"].attrs["grid"])


def read_pvh(path: str | Path) -> tuple[np.ndarray, np.ndarray] | None:
    """The stored PVH of the take file ``path``, or None when it has none.

    Returns:
        ``(pvh, centres)``: ``(T, 1 + C, X, Y, Z)`` float32 occupancy (the matte channel, then
        the semantic channels) and the ``(T, 3)`` float64 grid centres (world m).

    Raises:
        TakeFileError: not a complete take file.
    """
    check_take_file(path)
    with h5py.File(path, "r") as f:
        if "pvh" not in f:
            return None
        try:
            return f["pvh"][()].astype(np.float32), f["pvh_centres"][()]
        except _DAMAGE as exc:
            raise _damaged(path, exc) from None


def take_spec_of(path: str | Path) -> dict[str, Any] | None:
    """The TakeSpec dict (``TakeSpec.to_dict()``) the synthetic take file ``path`` was generated
    from (None for other takes).

    Raises:
        TakeFileError: not a complete take file, or its spec does not parse.
    """
    check_take_file(path)
    with h5py.File(path, "r") as f:
        if "spec" not in f.attrs:
            return None
        try:
            return json.loads(f.attrs["spec"])
        except _DAMAGE as exc:
            raise _damaged(path, exc) from None


def take_info_of(path: str | Path) -> TakeInfo:
    """The :class:`~synthcap.data.sample.TakeInfo` of the take file ``path`` (its performer's
    motion included), without its per-frame data.

    Raises:
        TakeFileError: not a complete take file, or its attributes are damaged.
    """
    path = Path(path)
    check_take_file(path)
    with h5py.File(path, "r") as f:
        try:
            return _info(f)
        except TakeFileError:
            raise
        except _DAMAGE as exc:
            raise _damaged(path, exc) from None


def take_inputs_of(path: str | Path) -> dict[str, Any] | None:
    """What a synthetic take records of what made it (:mod:`synthcap.data.provenance`).

    Args:
        path: a take file.

    Returns:
        ``{"inputs": tables, "inputs_digest": hex, "spec": TakeSpec dict, "synthesis_version":
        int}``, or None for a take without input tables (a real take, or one made by an
        older synthcap).

    Raises:
        TakeFileError: the file is not a complete take file, or its tables do not parse.
    """
    path = Path(path)
    check_take_file(path)
    with h5py.File(path, "r") as f:
        if INPUTS_KEY not in f.attrs:
            return None
        try:
            attrs = json.loads(f.attrs["attrs"])
            return {"inputs": json.loads(f.attrs[INPUTS_KEY]), "inputs_digest": str(f.attrs["inputs_digest"]),
                    "spec": json.loads(f.attrs["spec"]), "synthesis_version": attrs.get("synthesis_version")}
        except _DAMAGE as exc:
            raise _damaged(path, exc) from None


def file_contents(path: str | Path) -> dict[str, tuple]:
    """Every object of the HDF5 file ``path`` as comparable data, for telling whether two take
    files hold the same (whatever their byte layout: where HDF5 put each object).

    Returns:
        Object path -> ``("group", attributes)`` (``"/"`` for the root) or ``("dataset", shape,
        dtype, chunks, compression, compression_opts, shuffle, attributes, decoded bytes)``;
        array attributes as ``(bytes, dtype)``.

    Raises:
        TakeFileError: the file does not read.
    """
    path = Path(path)
    out: dict[str, tuple] = {}

    def attrs(obj: Any) -> dict[str, Any]:
        return {k: (v.tobytes(), v.dtype.str) if isinstance(v, np.ndarray) else v for k, v in obj.attrs.items()}

    def visit(name: str, obj: Any) -> None:
        if isinstance(obj, h5py.Dataset):
            data = np.ascontiguousarray(obj[()]).tobytes()
            out[name] = ("dataset", obj.shape, obj.dtype.str, obj.chunks, obj.compression, obj.compression_opts,
                         obj.shuffle, attrs(obj), data)
        else:
            out[name] = ("group", attrs(obj))

    try:
        with h5py.File(path, "r") as f:
            out["/"] = ("group", attrs(f))
            f.visititems(visit)
    except _DAMAGE as exc:
        raise _damaged(path, exc, "HDF5 file") from None
    return out


def take_paths(source: str | Path | Sequence[str | Path]) -> list[Path]:
    """The take files of ``source``: one ``.h5`` file, a list of them, or a generated folder.

    A folder gives the takes its ``index.json`` lists (written by ``synthcap generate``), or
    without an index every complete take ``*.h5`` in it (:func:`synthcap.data.hdf5_take.is_complete`:
    temporary ``.partial`` files and interrupted writes are skipped), sorted by name. Raises
    InputFormatError when nothing is found or the index lists files that are not there.
    """
    if isinstance(source, (str, Path)):
        source = Path(source)
        if source.is_dir():
            paths = _folder_takes(source)
            if not paths:
                raise InputFormatError("no take files to read: no complete take files (*.h5) in this folder", source)
            return paths
        if not source.is_file():
            raise InputFormatError("no such take file or folder", source)
        return [source]
    paths = [Path(p) for p in source]
    if not paths:
        raise ConfigError("take_paths: empty list of take files")
    for p in paths:
        if not p.is_file():
            raise InputFormatError("no such take file", p)
    return paths


def _folder_takes(folder: Path) -> list[Path]:
    if (folder / INDEX_FILE).is_file():
        return _index_takes(folder / INDEX_FILE)
    return [p for p in sorted(folder.glob(f"*{TAKE_SUFFIX}")) if is_complete(p)]


def _index_takes(index: Path) -> list[Path]:
    """The take files an ``index.json`` lists, which must all exist."""
    try:
        files = [str(entry["file"]) for entry in json.loads(index.read_text())["takes"]]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        expected = "{'takes': [{'file': ...}, ...]}"
        raise InputFormatError(f"not a readable take index (expected {expected}): {exc!r}", index) from None
    paths = [index.parent / name for name in files]
    missing = [p.name for p in paths if not p.is_file()]
    if missing:
        raise InputFormatError(
            f"the index lists {len(missing)} take file(s) that are not there ({', '.join(missing[:3])}); "
            "rerun synthcap generate on the folder to rebuild it",
            index,
        )
    return paths
