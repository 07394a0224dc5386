"""What to make of a TotalCapture sequence: :class:`TotalCaptureOptions` (frozen, validated).

The options decide every array of the imported take, so the cache (:mod:`.cache`) stores
:meth:`TotalCaptureOptions.to_dict` in each take file and reuses a file only when they match.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping

from synthcap.errors import ConfigError
from synthcap.vision.grid_keys import DEFAULT_RESOLUTION, DEFAULT_SIZE

MATTE_SOURCES = ("provided", "subtract")
IMU_CALIBRATIONS = ("files", "estimate")
STREAMS = ("video", "vicon", "imu")
# Bumped whenever the reader's output for the same files and options changes (cache key).
# 2: joint orientations stored, IMU-only sequences, the shared-reference calibration estimate.
READER_VERSION = 2
# Cache-key entries left out at their defaults, so that takes cached before the key existed stay valid.
_LEFT_OUT_AT_DEFAULT = {"pvh_resolution": DEFAULT_RESOLUTION, "pvh_size": DEFAULT_SIZE}


@dataclass(frozen=True)
class TotalCaptureOptions:
    """How a TotalCapture sequence becomes a take.

    Attributes:
        cameras: 1-based camera numbers to use, in this view order (``()``: all cameras of
            ``calibration.cal``).
        matte: ``"provided"`` (the dataset's matte videos) or ``"subtract"`` (the paper's
            HSV background subtraction of the RGB video against a clean plate).
        matte_snap: provided mattes within this of 0 or 1 become exactly 0 or 1: lossy
            video leaves faint ringing (up to about 10 / 255) in the flat background and
            foreground, which the PVH's product over views would carry (0: off).
        clean_plate: for ``"subtract"``: a folder of ``cam<k>.png`` / ``.jpg`` images or an
            ``.npz`` with ``plates (V_all, H, W, 3)`` uint8 RGB for all cameras in camera
            order, at the video's native size; ``""``: the per-pixel median over
            ``plate_samples`` frames spread over the take.
        plate_samples: frames per camera the estimated clean plate is the median of.
        subtraction_threshold, subtraction_presmooth: HSV-cone distance threshold and
            Gaussian pre-smoothing (px) of the subtraction (real video is noisier than
            renders: see :class:`synthcap.vision.matting.SubtractionConfig`).
        detections: 2D detections for the semantic channel: a folder holding one folder per
            camera (``cam1`` .. ``camN``, or any name ending in the camera number) of
            OpenPose ``*_keypoints.json`` files, or an ``.npz`` (:mod:`.detections`); ``""``:
            no semantic channel (the PVH is then the matte channel only).
        semantic_mode: channel mode of :mod:`synthcap.vision.semantic` (as synthetic takes).
        semantic_missing, semantic_sigma: what a camera that misses a joint does to its
            channel (``zero`` or ``abstain``) and the belief width factor, as the synthetic
            ``[vision]`` keys: a net pretrained on synthetic takes needs the same channels.
        imu_calibration: ``"files"`` (the sequence's ``calib_imu_ref/bone`` files) or
            ``"estimate"`` (re-estimated from the IMU and Vicon orientations of the
            ``calibration_frames`` frames from ``calibration_start``, of the take as aligned:
            one reference rotation shared by the sensors and one offset per sensor,
            :func:`synthcap.imu.calibration.calibrate_from_motion`).
        calibration_start, calibration_frames: the window ``"estimate"`` uses (default the
            first 600 frames: 10 s at 60 Hz).
        frame_step: keep every ``frame_step``-th aligned frame (the take's fps is 60 / step).
        max_frames: keep at most this many frames (0: all); after ``frame_step``.
        offsets: frames dropped at the start of one stream of one take, keys
            ``"<take>.<stream>"`` (``"s1_walking2.video"``; streams: video, vicon, imu) or
            ``"<take>"`` (= its video). Default: all streams start together.
        width: output image width in pixels (0: native; otherwise images are resized,
            height in proportion, and the cameras scaled with them).
        pvh: also store each frame's PVH (matte + semantic channels on the grid below,
            centred from the mattes) so training and evaluation need not recompute it.
        pvh_resolution, pvh_size: the PVH's grid, ``pvh_resolution`` voxels per axis of a cube
            of ``pvh_size`` metres (default 30^3 over 2 m, the paper's): the keys and checks of
            the generator's ``[output] pvh_resolution / pvh_size``. A convnet refuses volumes of
            another grid than its training takes', so a net trained on 16^3 synthetic takes
            needs real takes imported on 16^3.
        rgb: also store the RGB frames (large: off by default).
    """

    cameras: tuple[int, ...] = ()
    matte: str = "provided"
    matte_snap: float = 0.05
    clean_plate: str = ""
    plate_samples: int = 32
    subtraction_threshold: float = 0.1
    subtraction_presmooth: float = 1.0
    detections: str = ""
    semantic_mode: str = "groups"
    semantic_missing: str = "zero"
    semantic_sigma: float = 1.0
    imu_calibration: str = "files"
    calibration_start: int = 0
    calibration_frames: int = 600
    frame_step: int = 1
    max_frames: int = 0
    offsets: Mapping[str, int] = field(default_factory=dict)
    width: int = 0
    pvh: bool = True
    rgb: bool = False
    pvh_resolution: int = DEFAULT_RESOLUTION
    pvh_size: float = DEFAULT_SIZE

    def __post_init__(self) -> None:
        object.__setattr__(self, "cameras", tuple(int(c) for c in self.cameras))
        object.__setattr__(self, "offsets", MappingProxyType({str(k): int(v) for k, v in dict(self.offsets).items()}))
        self._check()

    def _check(self) -> None:
        if any(c < 1 for c in self.cameras) or len(set(self.cameras)) != len(self.cameras):
            raise ConfigError(f"TotalCaptureOptions.cameras: distinct 1-based camera numbers, got {self.cameras}")
        if self.matte not in MATTE_SOURCES:
            raise ConfigError(f"TotalCaptureOptions.matte must be one of {MATTE_SOURCES}, got {self.matte!r}")
        if self.imu_calibration not in IMU_CALIBRATIONS:
            raise ConfigError(
                f"TotalCaptureOptions.imu_calibration must be one of {IMU_CALIBRATIONS}, got {self.imu_calibration!r}")
        # deferred: vision.semantic loads cv2 and mujoco, voxel_grid numpy; the options are on the CLI parser path
        from synthcap.vision.semantic import MODES, check_missing
        from synthcap.vision.voxel_grid import config_grid

        config_grid(self.pvh_resolution, self.pvh_size, "TotalCaptureOptions")  # as [output] pvh_resolution / pvh_size

        if self.semantic_mode not in MODES:
            raise ConfigError(f"TotalCaptureOptions.semantic_mode must be one of {MODES}, got {self.semantic_mode!r}")
        check_missing(self.semantic_mode, self.semantic_missing, "TotalCaptureOptions.semantic_missing")
        if not self.semantic_sigma > 0:
            raise ConfigError(f"TotalCaptureOptions.semantic_sigma must be > 0, got {self.semantic_sigma!r}")
        for name, low in (("plate_samples", 1), ("calibration_start", 0), ("calibration_frames", 2), ("frame_step", 1),
                          ("max_frames", 0), ("width", 0)):  # fmt: skip
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < low:
                raise ConfigError(f"TotalCaptureOptions.{name} must be an integer >= {low}, got {value!r}")
        if not 0.0 <= self.matte_snap < 0.5:
            raise ConfigError(f"TotalCaptureOptions.matte_snap must be in [0, 0.5), got {self.matte_snap!r}")
        if not self.subtraction_threshold > 0 or not self.subtraction_presmooth >= 0:
            raise ConfigError("TotalCaptureOptions: subtraction_threshold must be > 0 and subtraction_presmooth >= 0, "
                              f"got {self.subtraction_threshold!r}, {self.subtraction_presmooth!r}")
        for key, value in self.offsets.items():
            if value < 0:
                raise ConfigError(f"TotalCaptureOptions.offsets[{key!r}] must be >= 0 frames, got {value}")
            if "." in key and key.rsplit(".", 1)[1] not in STREAMS:
                raise ConfigError(f"TotalCaptureOptions.offsets: key {key!r} must be '<take>' or '<take>.<stream>' "
                                  f"with stream one of {STREAMS}")

    def __hash__(self) -> int:
        return hash(tuple(sorted(self.offsets.items())) + tuple(
            getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "offsets"))

    def offset(self, take: str, stream: str) -> int:
        """Frames dropped at the start of one stream of one take.

        Args:
            take: the take name (``"s1_walking2"``).
            stream: one of :data:`STREAMS`; ``"video"`` also reads a bare ``"<take>"`` key.

        Returns:
            The offset (frames, ``>= 0``; 0 when none is set).
        """
        value = self.offsets.get(f"{take}.{stream}")
        if value is None and stream == "video":
            value = self.offsets.get(take)
        return int(value or 0)

    def for_take(self, take: str) -> dict[str, Any]:
        """The options that matter for one take, as JSON: the cache key.

        Args:
            take: the take name (``"s1_walking2"``).

        Returns:
            :meth:`to_dict` with ``offsets`` replaced by the take's own ``{stream: frames}`` and
            ``reader_version`` (:data:`READER_VERSION`) added.
        """
        d = self.to_dict()
        d["offsets"] = {s: self.offset(take, s) for s in STREAMS}
        d["reader_version"] = READER_VERSION
        return d

    @property
    def grid(self):
        """The PVH's :class:`~synthcap.vision.voxel_grid.VoxelGrid` (:attr:`pvh_resolution`
        voxels per axis over :attr:`pvh_size` metres)."""
        from synthcap.vision.voxel_grid import VoxelGrid  # deferred: numpy; the options are on the CLI parser path

        return VoxelGrid(self.pvh_resolution, self.pvh_size)

    def on_grid(self, record: Mapping[str, Any]) -> "TotalCaptureOptions":
        """These options with the PVH on the cubic grid of ``record`` (a grid record,
        :func:`~synthcap.vision.voxel_grid.grid_record`: ``resolution`` voxels and ``size`` metres
        per axis); unchanged for a grid that is not a cube (which no config makes: a convnet's grid
        check then names both grids)."""
        resolution, size = record["resolution"], record["size"]
        if len(set(resolution)) != 1 or len(set(size)) != 1:
            return self
        return dataclasses.replace(self, pvh_resolution=int(resolution[0]), pvh_size=float(size[0]))

    def to_dict(self) -> dict[str, Any]:
        """Every option as JSON-ready values (``cameras`` a list, ``offsets`` a dict), less
        the grid keys at their defaults (the cache key of older files)."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["cameras"] = list(self.cameras)
        d["offsets"] = dict(self.offsets)
        for key, default in _LEFT_OUT_AT_DEFAULT.items():
            if d[key] == default:
                del d[key]
        return d
