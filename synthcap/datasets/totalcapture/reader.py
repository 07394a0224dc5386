"""One TotalCapture sequence as a take of the project's one sample type.

:func:`read_sequence` reads the small files at once (cameras, Vicon, IMU, calibration) and
returns a :class:`TotalCaptureTake`, which streams the videos: :meth:`~TotalCaptureTake.samples`
decodes one frame per camera at a time. It offers what
:func:`synthcap.data.hdf5_take.write_take` writes (``info``, ``num_frames``, ``samples()``,
``joints``, ``imu_arrays()``, ``pvh_grid`` / ``pvh(sample)``), so a real take caches into
the same HDF5 schema as a synthetic one and everything downstream sees no difference.

Conversions (only here, at the boundary): Vicon inches / Y up / xyzw -> metres / Z up /
wxyz (:mod:`synthcap.motion.totalcapture_gt`); ``calibration.cal``'s Y-up extrinsics -> Z up
(:func:`read_cameras`); the IMU calibration files' Y-up frames ->
Z up (:mod:`synthcap.imu.formats`); ``.sensors`` values stay as Xsens gives them (sensor
-> IMU world, sensor-frame vectors). Images: matte ``(V, H, W)`` float32 in [0, 1] from
the matte video's grey level (values within ``matte_snap`` of 0 or 1 snapped to them) or
the paper's HSV background subtraction; cameras scaled with the images (``Camera.scaled``). IMU frames where a sensor's orientation or
acceleration is not finite, or whose quaternion is not of unit norm (a zero quaternion),
are invalid (``imu_valid`` False, that sensor's values NaN), and so are non-finite gyro or
magnetometer values; values no body produces (|acceleration| > :data:`MAX_ACCELERATION`,
|gyro| > :data:`MAX_GYRO`) stop the reader with the file and line.

IMU-only sequences: a sequence with the Vicon files and a ``.sensors`` file but no video at
all (no RGB, no matte video; calibration.cal not needed) is read without cameras: a take of
zero views (``info.cameras == ()``, mattes ``(T, 0, 0, 0)``, no PVH), whose
``attrs["vision"]`` says why, for the rows the IMUs give (Solved IMU, IMU-LSTM).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from synthcap import rotations
from synthcap.cameras import read_calibration
from synthcap.cameras.model import Camera
from synthcap.data.sample import Sample, TakeInfo
from synthcap.datasets.totalcapture.alignment import Alignment, align
from synthcap.datasets.totalcapture.detections import DetectionTable, load_detections
from synthcap.datasets.totalcapture.layout import SequenceSources, TotalCaptureIndex, discover
from synthcap.datasets.totalcapture.options import TotalCaptureOptions
from synthcap.datasets.totalcapture.video import VideoStream, estimate_clean_plate, matte_image
from synthcap.errors import ConfigError, InputFormatError, SensorFormatError
from synthcap.imu import formats
from synthcap.imu.calibration import calibrate_from_motion, find_calibration_window
from synthcap.imu.readings import ImuCalibration
from synthcap.motion.joint_sets import IMU_NAMES, IMU_SEGMENTS, TC21
from synthcap.motion.totalcapture_gt import TOTALCAPTURE_FPS, read_totalcapture_gt
from synthcap.npz_input import NpzArrays
from synthcap.vision.frame_hull import FrameHull
from synthcap.vision.matting import SubtractionConfig, background_subtraction_matte
from synthcap.vision.semantic import channel_names, semantic_channels_from_detections

SOURCE = "totalcapture"
PLATE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp")
# An orientation this far from unit norm (e.g. all zeros) is a dropout, not a rotation.
MAX_QUATERNION_NORM_ERROR = 0.1
# No body part accelerates or turns like this (100 g, 16 turns a second): a corrupt file.
MAX_ACCELERATION = 1000.0  # m/s^2
MAX_GYRO = 100.0  # rad/s
IMU_ONLY_NOTE = ("none: the sequence has no video or matte video (IMU and Vicon files only), so the take has no "
                 "cameras and the vision rows (PVH, Tri-CPM, fusion) cannot be computed; the IMU rows can")


def snap_matte(matte: np.ndarray, snap: float) -> np.ndarray:
    """Snap matte values within ``snap`` of 0 or 1 to exactly 0 or 1 (compression ringing).

    Args:
        matte: float matte in [0, 1], any shape (modified in place).
        snap: the margin, in [0, 0.5); 0 leaves the matte as it is.

    Returns:
        ``matte``.
    """
    if snap > 0:
        matte[matte < snap] = 0.0
        matte[matte > 1.0 - snap] = 1.0
    return matte


def read_cameras(path: str | Path) -> list[Camera]:
    """The cameras of a TotalCapture ``calibration.cal`` in synthcap's Z-up world.

    The file maps the Vicon world (Y up, metres: the ground truth's inches x 0.0254) to the
    camera, ``x_cam = R x_yup + t``; with ``x_zup = C x_yup`` (C = ``Y_UP_TO_Z_UP``) that is
    ``R C^T`` in the Z-up world, ``t`` unchanged.

    Args:
        path: the ``calibration.cal``.

    Returns:
        ``cam1 .. camN`` at the native image size (pixels), world Z-up, metres.

    Raises:
        CalibrationFormatError: a malformed file (:func:`~synthcap.cameras.read_calibration`).
    """
    return [c.in_world(rotations.Y_UP_TO_Z_UP) for c in read_calibration(path)]


def select_cameras(cameras: list[Camera], numbers: tuple[int, ...], width: int, path: Path) -> tuple[list[int], list[Camera]]:
    """The chosen cameras, scaled to the output width.

    Args:
        cameras: every camera of the calibration, in camera order.
        numbers: 1-based camera numbers; empty chooses all.
        width: output image width (px; the height follows the aspect ratio); 0 keeps the
            native size.
        path: the calibration file, for the message.

    Returns:
        ``(numbers, cameras)``: the 1-based numbers and their cameras, in that order.

    Raises:
        ConfigError: a number beyond the calibration's cameras.
    """
    numbers = list(numbers) or list(range(1, len(cameras) + 1))
    bad = [k for k in numbers if k > len(cameras)]
    if bad:
        raise ConfigError(f"cameras {bad} asked for, but {path} has {len(cameras)} cameras")
    chosen = [cameras[k - 1] for k in numbers]
    if width:
        chosen = [c.scaled(width, max(1, int(round(c.height * width / c.width)))) for c in chosen]
    return numbers, chosen


def _load_plates(source: str, numbers: list[int], sizes: list[tuple[int, int]]) -> list[np.ndarray]:
    """Given clean plates ``(H, W, 3)`` uint8 RGB of the chosen cameras (see the options)."""
    path = Path(source)
    if path.is_file() and path.suffix == ".npz":
        with NpzArrays(path, "clean-plate npz ('plates' (V, H, W, 3) uint8 RGB)") as data:
            plates = data["plates"]
        if (plates.ndim != 4 or plates.shape[-1] != 3 or plates.dtype != np.uint8 or len(plates) < max(numbers)
                or min(plates.shape[1:3]) < 1):
            raise InputFormatError(f"plates must be (V >= {max(numbers)}, H, W, 3) uint8, got {plates.shape} {plates.dtype}", path)
        images = [plates[k - 1] for k in numbers]
    elif path.is_dir():
        images = []
        for k in numbers:
            found = [p for ext in PLATE_EXTENSIONS if (p := path / f"cam{k}{ext}").is_file()]
            if not found:
                raise InputFormatError(f"no clean plate cam{k}.png (or .jpg) for camera {k}", path)
            image = cv2.imread(str(found[0]), cv2.IMREAD_COLOR)
            if image is None:
                raise InputFormatError("OpenCV cannot read this image", found[0])
            images.append(cv2.cvtColor(image, cv2.COLOR_BGR2RGB))
    else:
        raise InputFormatError("no such clean-plate folder or .npz file", path)
    return [cv2.resize(im, size, interpolation=cv2.INTER_AREA) if (im.shape[1], im.shape[0]) != size else im
            for im, size in zip(images, sizes)]  # fmt: skip


def missing_files(src: SequenceSources, numbers: list[int], options: TotalCaptureOptions) -> list[str]:
    """What a sequence lacks to be read with some options.

    Args:
        src: the sequence's files.
        numbers: the 1-based cameras wanted.
        options: which videos (RGB for ``matte="subtract"`` or ``rgb``, matte videos for
            ``"provided"``) and whether the IMU calibration files count.

    Returns:
        One readable line per absent file; empty when it can be read.
    """
    return src.missing(numbers, videos=options.matte == "subtract" or options.rgb,
                       mattes=options.matte == "provided", imu_calibration=options.imu_calibration == "files")


class _ImuData:
    """A sequence's IMU arrays ``(K, S, .)`` in IMU_NAMES order (invalid readings NaN, see the
    module notes), ``valid (K, S)``, and whether gyro / magnetometer exist (AuxFields)."""

    def __init__(self, src: SequenceSources):
        path = src.aux or src.sensors
        data = formats.read_sensors(path, IMU_NAMES)
        shape = data.acceleration.shape
        self.aux = data.gyro is not None
        self.arrays = {"orientation": data.orientation, "acceleration": data.acceleration,
                       "gyro": data.gyro if self.aux else np.full(shape, np.nan),
                       "magnetometer": data.magnetometer if self.aux else np.full(shape, np.nan)}  # fmt: skip
        for name, limit in (("acceleration", MAX_ACCELERATION), ("gyro", MAX_GYRO)):
            _refuse_implausible(self.arrays[name], limit, name, path)
        norm = np.linalg.norm(data.orientation, axis=-1)
        self.valid = (np.abs(norm - 1.0) < MAX_QUATERNION_NORM_ERROR) & np.isfinite(data.acceleration).all(-1)
        if self.aux:
            self.valid &= np.isfinite(data.gyro).all(-1) & np.isfinite(data.magnetometer).all(-1)
        for values in self.arrays.values():
            values[~self.valid] = np.nan
        self.num_frames = shape[0]

    def rows(self, rows: slice) -> dict[str, np.ndarray]:
        out = {n: np.array(v[rows], np.float64) for n, v in self.arrays.items()}
        out["valid"] = self.valid[rows].copy()
        return out


def _refuse_implausible(values: np.ndarray, limit: float, what: str, path: Path) -> None:
    """InputFormatError naming the file and line of the first ``(K, S, 3)`` vector whose norm
    is finite and beyond ``limit``."""
    norm = np.linalg.norm(np.where(np.isfinite(values), values, 0.0), axis=-1)
    bad = np.argwhere(norm > limit)
    if len(bad):
        k, s = bad[0]
        raise SensorFormatError(f"sensor {IMU_NAMES[s]} frame {k + 1}: |{what}| = {norm[k, s]:.4g}, beyond the "
                                f"{limit:g} no body reaches (a corrupt file?)", path, _sensor_line(path, k, IMU_NAMES[s]))


def _sensor_line(path: Path, frame: int, name: str) -> int | None:
    """The 1-based line of sensor ``name`` in frame ``frame`` (0-based) of a ``.sensors`` file
    (looked up again in the text: only on the way to an error)."""
    wanted, current = str(frame + 1), None
    for number, line in enumerate(path.read_text(errors="replace").splitlines(), start=1):
        fields = line.strip().split("\t")
        if len(fields) == 1 and fields[0].isdigit() and number > 1:
            current = fields[0]
        elif current == wanted and fields[0].strip() == name:
            return number
    return None


class TotalCaptureTake:
    """A TotalCapture sequence, read lazily frame by frame (see the module notes).

    Videos are opened per :meth:`samples` pass and closed at its end.

    Args:
        sources: the sequence's files (:func:`discover`).
        options: what to make of them.

    Attributes:
        info: the :class:`TakeInfo` (cameras at the output size, world Z-up metres; 60 Hz /
            ``frame_step``).
        num_frames: frames ``T``. alignment: the :class:`Alignment` (stream lengths and starts).
        joints: ``(T, 21, 3)`` TC21 joint positions, world Z-up metres.
        joint_orientations: ``(T, 21, 4)`` wxyz bone -> world.
        sources: the files.

    Raises:
        InputFormatError: ambiguous or missing files, or a malformed one.
        ConfigError: an option does not fit the data (camera numbers, detections on an
            IMU-only sequence, a calibration window past the take or one that determines no
            calibration).
    """

    def __init__(self, sources: SequenceSources, options: TotalCaptureOptions = TotalCaptureOptions()):
        self.sources, self.options = sources, options
        if sources.duplicates:
            raise InputFormatError(f"ambiguous files for {sources.name}: {'; '.join(sources.duplicates)}", sources.root)
        self.imu_only = sources.imu_only
        if self.imu_only:
            self.numbers, self.cameras, self.native = [], [], []
        else:
            if sources.calibration is None:
                raise InputFormatError(f"no calibration.cal for {sources.name} (at the root or in its folder)", sources.root)
            all_cameras = read_cameras(sources.calibration)
            self.numbers, self.cameras = select_cameras(all_cameras, options.cameras, options.width, sources.calibration)
            self.native = [(all_cameras[k - 1].width, all_cameras[k - 1].height) for k in self.numbers]
        missing = missing_files(sources, self.numbers, options)
        if missing:
            raise InputFormatError(f"cannot read {sources.name}, files missing: {'; '.join(missing)}", sources.root)
        positions, orientations = read_totalcapture_gt(sources.gt_pos, sources.gt_ori)
        imu = _ImuData(sources)
        self.alignment = self._align(positions.shape[0], imu.num_frames)
        a = self.alignment
        vicon, imu_rows = a.rows("vicon"), a.rows("imu")
        self.joints, self.joint_orientations = positions[vicon], orientations[vicon]
        self._imu = imu.rows(imu_rows)
        if options.detections and self.imu_only:
            raise ConfigError(f"{sources.name}: 2D detections given, but the sequence has no video (IMU and Vicon only)")
        self.detections: DetectionTable | None = (
            load_detections(options.detections, self.numbers) if options.detections else None)
        calibration = self._calibration(imu, orientations)
        self.info = self._info(calibration, imu)
        self._plates: list[np.ndarray] | None = None
        self._hull = None
        if options.pvh and not self.imu_only:
            self._hull = FrameHull(self.cameras, options.grid)  # the synthetic takes' per-frame PVH, on their grid keys

    # ------------------------------------------------------------------ setup
    @property
    def num_frames(self) -> int:
        """Frames ``T`` of the take, as aligned and subsampled."""
        return self.alignment.num_frames

    @property
    def sizes(self) -> list[tuple[int, int]]:
        """Per chosen camera, the output image ``(width, height)`` in pixels."""
        return [(c.width, c.height) for c in self.cameras]

    def _video_paths(self, kind: str) -> list[Path]:
        found = self.sources.mattes if kind == "mattes" else self.sources.videos
        return [found[k] for k in self.numbers]

    def _video_kinds(self) -> list[str]:
        if self.imu_only:
            return []
        kinds = ["mattes"] if self.options.matte == "provided" else ["videos"]
        if self.options.rgb and "videos" not in kinds:
            kinds.append("videos")
        return kinds

    def _align(self, vicon_frames: int, imu_frames: int) -> Alignment:
        lengths: dict[str, int] = {"vicon": vicon_frames, "imu": imu_frames}
        per_file = {}
        for kind in self._video_kinds():
            for k, path in zip(self.numbers, self._video_paths(kind)):
                with VideoStream(path) as video:
                    per_file[f"{'matte' if kind == 'mattes' else 'video'} cam{k}"] = video.num_frames
        if per_file:
            lengths["video"] = min(per_file.values())
        lengths.update(per_file)
        name = self.sources.name
        starts = {s: self.options.offset(name, s) for s in ("video", "vicon", "imu") if s in lengths}
        return align(lengths, starts, self.options.frame_step, self.options.max_frames, name)

    def _calibration(self, imu: _ImuData, orientations: np.ndarray) -> ImuCalibration:
        if self.options.imu_calibration == "files":
            return formats.read_calibration(self.sources.imu_ref, self.sources.imu_bone, IMU_NAMES)
        # A window of the take as aligned (offsets applied, every frame, not subsampled).
        v0, i0 = self.alignment.starts["vicon"], self.alignment.starts["imu"]
        total = min(orientations.shape[0] - v0, imu.num_frames - i0)
        segments = [TC21.index(IMU_SEGMENTS[s]) for s in IMU_NAMES]
        bones = orientations[v0 : v0 + total][:, segments]
        measured = imu.arrays["orientation"][i0 : i0 + total]
        start, n = self.options.calibration_start, self.options.calibration_frames
        if start >= total:
            raise ConfigError(f"{self.sources.name}: calibration_start {start} is past the take's {total} frames")
        window = slice(start, min(start + n, total))
        try:
            return calibrate_from_motion(measured[window], bones[window], names=IMU_NAMES)
        except ConfigError as exc:
            found = find_calibration_window(measured, bones, start, n)
            fix = ("no window of this take determines it: use the dataset's calibration files (--imu-calibration files)"
                   if found is None else f"frames {found[0]}-{found[0] + found[1]} do: --calibration-start {found[0]} "
                   f"--calibration-frames {found[1]}")
            raise ConfigError(f"{self.sources.name}: imu_calibration='estimate' from frames {window.start}-{window.stop} "
                              f"({(window.stop - window.start) / TOTALCAPTURE_FPS:.1f} s): {exc}; {fix}") from None

    def _info(self, calibration: ImuCalibration, imu: _ImuData) -> TakeInfo:
        src, opts = self.sources, self.options
        semantic = () if self.detections is None else channel_names(opts.semantic_mode, self.detections.joint_names)
        files = {k: str(getattr(src, k)) for k in ("calibration", "gt_pos", "gt_ori", "sensors", "aux", "imu_ref", "imu_bone")
                 if getattr(src, k) is not None}  # fmt: skip
        files.update({f"{kind[:-1]} cam{k}": str(p) for kind in self._video_kinds()
                      for k, p in zip(self.numbers, self._video_paths(kind))})  # fmt: skip
        if self.imu_only:
            semantic_note = IMU_ONLY_NOTE
        elif self.detections is None:
            semantic_note = "none: no 2D detections given, so the PVH has the matte channel only"
        else:
            semantic_note = f"detections from {self.detections.source} ({opts.semantic_mode} channels)"
        return TakeInfo(
            name=src.name, source=SOURCE, fps=TOTALCAPTURE_FPS / opts.frame_step, cameras=tuple(self.cameras),
            imu_names=IMU_NAMES, imu_calibration=calibration, semantic_channels=semantic,
            motion_type=src.sequence, subject=src.subject,
            attrs={"root": str(src.root), "layout": src.layout, "files": files, "alignment": self.alignment.to_dict(),
                   "options": opts.for_take(src.name), "camera_numbers": self.numbers,
                   "imu_calibration": opts.imu_calibration, "imu_aux_fields": imu.aux, "semantic": semantic_note,
                   "vision": IMU_ONLY_NOTE if self.imu_only else "cameras and videos",
                   "pvh_channels": [] if self.imu_only else ["matte", *semantic], "matte": opts.matte},
        )  # fmt: skip

    # ------------------------------------------------------------------ frames
    def imu_arrays(self) -> dict[str, np.ndarray]:
        """The take's IMU arrays, in :data:`~synthcap.motion.joint_sets.IMU_NAMES` order, as Xsens
        gives them (invalid readings NaN).

        Returns:
            ``orientation (T, S, 4)`` wxyz sensor -> IMU world, ``acceleration (T, S, 3)`` m/s^2,
            ``gyro (T, S, 3)`` rad/s and ``magnetometer (T, S, 3)`` in the sensor frame (NaN
            without an AuxFields file), ``valid (T, S)`` bool.
        """
        return dict(self._imu)

    def clean_plates(self) -> list[np.ndarray]:
        """The clean plate of every chosen camera: given (``options.clean_plate``) or estimated
        from the video (cached after the first call).

        Returns:
            Per camera, ``(H, W, 3)`` uint8 RGB at the output size.

        Raises:
            InputFormatError: a given plate is missing or unreadable, or a video is.
        """
        if self._plates is None:
            a, sizes = self.alignment, self.sizes
            if self.options.clean_plate:
                self._plates = _load_plates(self.options.clean_plate, self.numbers, sizes)
            else:
                self._plates = [estimate_clean_plate(p, size, a.starts["video"], a.num_frames, a.step, self.options.plate_samples)
                                for p, size in zip(self._video_paths("videos"), sizes)]  # fmt: skip
        return self._plates

    def samples(self) -> Iterator[Sample]:
        """All frames in order, decoding one frame per camera and video at a time.

        Yields:
            One :class:`~synthcap.data.sample.Sample` per take frame (module notes: mattes
            ``(V, H, W)`` float32 in [0, 1], joints ``(21, 3)`` world Z-up metres, IMU readings,
            semantic channels when detections are given).

        Raises:
            InputFormatError: a video cannot be read or ends early.
        """
        streams = {kind: [VideoStream(p, size) for p, size in zip(self._video_paths(kind), self.sizes)]
                   for kind in self._video_kinds()}  # fmt: skip
        flat = [s for group in streams.values() for s in group]
        jobs = [(s, kind == "mattes") for kind, group in streams.items() for s in group]
        # OpenCV decodes without the GIL: one thread per video decodes the cameras in parallel.
        pool = ThreadPoolExecutor(max_workers=max(1, min(len(flat), os.cpu_count() or 1)))
        try:
            plates = self._plates_if_needed()
            for t in range(self.num_frames):
                frame = self._video_frame(t)
                decoded = list(pool.map(lambda job: job[0].read(frame, grey=job[1]), jobs))
                images, k = {}, 0
                for kind, group in streams.items():
                    images[kind], k = np.stack(decoded[k : k + len(group)]), k + len(group)
                yield self._sample(t, frame, images, plates)
        finally:
            pool.shutdown()
            for s in flat:
                s.close()

    def sample(self, t: int) -> Sample:
        """Frame ``t`` alone (seeks in every video; use :meth:`samples` to go through a take).

        Args:
            t: 0-based take frame.

        Returns:
            The sample (as :meth:`samples` yields it).

        Raises:
            IndexError: ``t`` outside ``[0, num_frames)``.
            InputFormatError: a video cannot be read.
        """
        if not 0 <= t < self.num_frames:
            raise IndexError(f"take {self.info.name!r} has {self.num_frames} frames, asked for frame {t}")
        frame = self._video_frame(t)
        images = {}
        for kind in self._video_kinds():
            frames = []
            for p, size in zip(self._video_paths(kind), self.sizes):
                with VideoStream(p, size) as video:
                    frames.append(video.read(frame, grey=kind == "mattes"))
            images[kind] = np.stack(frames)
        return self._sample(t, frame, images, self._plates_if_needed())

    def _video_frame(self, t: int) -> int | None:
        return None if self.imu_only else self.alignment.frame("video", t)

    def _plates_if_needed(self) -> list[np.ndarray] | None:
        return self.clean_plates() if self.options.matte == "subtract" and not self.imu_only else None

    def _mattes(self, images: dict[str, np.ndarray], plates: list[np.ndarray] | None) -> np.ndarray:
        if self.imu_only:
            return np.zeros((0, 0, 0), np.float32)
        if plates is None:
            return snap_matte(matte_image(images["mattes"]), self.options.matte_snap)
        config = SubtractionConfig(threshold=self.options.subtraction_threshold, presmooth=self.options.subtraction_presmooth)
        return np.stack([background_subtraction_matte(f, p, config=config) for f, p in zip(images["videos"], plates)])

    def _sample(self, t: int, video_frame: int | None, images: dict[str, np.ndarray], plates) -> Sample:
        semantic = None
        if self.detections is not None:
            det = self.detections.at(video_frame, self.cameras, self.native)
            w, h = self.sizes[0]
            o = self.options
            semantic = semantic_channels_from_detections(det, w, h, o.semantic_mode, sigma=det.sigma * o.semantic_sigma,
                                                         missing=o.semantic_missing)
        imu = self._imu
        return Sample(
            take=self.info, index=t, mattes=self._mattes(images, plates), joints=self.joints[t].copy(),
            imu_orientation=imu["orientation"][t], imu_acceleration=imu["acceleration"][t], imu_gyro=imu["gyro"][t],
            imu_magnetometer=imu["magnetometer"][t], imu_valid=imu["valid"][t], semantic=semantic,
            rgb=images.get("videos") if self.options.rgb else None, joint_orientations=self.joint_orientations[t].copy(),
        )  # fmt: skip

    # ------------------------------------------------------------------ PVH
    @property
    def pvh_grid(self):
        """The :class:`~synthcap.vision.voxel_grid.VoxelGrid` of :meth:`pvh` (None without ``options.pvh``)."""
        return None if self._hull is None else self._hull.grid

    def pvh(self, sample: Sample) -> tuple[np.ndarray, np.ndarray]:
        """The probabilistic visual hull of one sample.

        Args:
            sample: a sample of this take.

        Returns:
            ``(pvh, centre)``: ``(1 + C, X, Y, Z)`` float32 (matte, then semantic channels) on
            :attr:`pvh_grid`, and the grid's ``(3,)`` centre, world Z-up metres.

        Raises:
            ConfigError: the take was read with ``pvh=False``.
        """
        if self._hull is None:
            raise ConfigError(f"take {self.info.name!r} was read with pvh=False")
        return self._hull.of_sample(sample)

    def close(self) -> None:
        """Nothing stays open between :meth:`samples` passes; here for the ``with`` protocol."""

    def __enter__(self) -> "TotalCaptureTake":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_sequence(root: str | Path | TotalCaptureIndex, subject: str, sequence: str,
                  options: TotalCaptureOptions = TotalCaptureOptions()) -> TotalCaptureTake:
    """One sequence of the dataset as a :class:`TotalCaptureTake`.

    Args:
        root: a folder in either layout, or its :func:`discover` index.
        subject: ``"S1"`` (any case).
        sequence: ``"walking2"``.
        options: what to make of it.

    Returns:
        The take; the small files are read now, the videos frame by frame later.

    Raises:
        InputFormatError: the sequence is not there, a file it needs is missing (all
            missing files are listed) or malformed (file and line named).
        ConfigError: an option does not fit the data (e.g. a camera number beyond the calibration).
    """
    index = root if isinstance(root, TotalCaptureIndex) else discover(root)
    return TotalCaptureTake(index.get(subject, sequence), options)
