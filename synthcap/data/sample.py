"""The one sample type shared by synthetic and real (TotalCapture) data.

A :class:`Take` is a sequence: its constant parts (:class:`TakeInfo`: cameras, IMU
calibration, skeleton joints, provenance) and per-frame arrays. :meth:`Take.sample` gives
one :class:`Sample` (a frame and its ground truth). Everything downstream (PVH, IMU solve,
models, evaluation) sees only these types, never where they came from.

Frames and units: world is synthcap's Z-up world in metres; IMU quantities are as
:class:`synthcap.imu.readings.ImuReadings` documents them (orientation sensor -> IMU world
wxyz, acceleration = specific force in the sensor frame m/s^2, gyro rad/s in the sensor
frame, magnetometer a.u. in the sensor frame). Joints are the TotalCapture 21-joint
skeleton (``joint_sets.TC21`` order); ``tc17`` / ``tc16`` are selections of it.
Root-relative joints subtract the Hips joint.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from synthcap.cameras.model import Camera
from synthcap.errors import InputFormatError
from synthcap.imu.readings import ImuCalibration
from synthcap.motion.joint_sets import IMU_NAMES, JOINT_SETS, TC21
from synthcap.motion.skeleton import Motion

ROOT_JOINT = "Hips"


@dataclass(frozen=True)
class TakeInfo:
    """What is constant over a take.

    Attributes:
        name: take identifier (e.g. ``"s1_walking2"`` or ``"synth_000012"``).
        source: ``"synthetic"`` or ``"totalcapture"``.
        fps: frame rate of every per-frame array, Hz.
        cameras: the calibrated views, in view order.
        imu_names: sensor names in sensor order (``IMU_NAMES``).
        imu_calibration: R_iw / R_ib per sensor as the take's calibration gives them
            (estimated from the T-pose for synthetic takes, the dataset's files for real).
        semantic_channels: names of the semantic image channels (empty when absent).
        motion_type: label of the motion (``"walk"``, ``"acting"``, ...), for per-type tables.
        subject: performer id (``"S1"``; for synthetic takes the body shape id).
        attrs: provenance: the full generation config and seed (synthetic) or file paths
            (real). JSON-serialisable. A synthetic take's ``attrs["inputs"]`` holds the
            resolved tables of everything it was made with and ``attrs["inputs_digest"]``
            their digest (:mod:`synthcap.data.provenance`).
        performer: the performer's motion of a synthetic take: its own skeleton (offsets in
            metres) and its root positions (m, world) and local wxyz rotations at ``fps``,
            exactly the motion the IMUs were simulated on and the body was posed by (None
            for real takes, whose performer comes from their ground-truth joint frames, and
            for synthetic takes made before the take stored it).
    """

    name: str
    source: str
    fps: float
    cameras: tuple[Camera, ...]
    imu_names: tuple[str, ...] = IMU_NAMES
    imu_calibration: ImuCalibration | None = None
    semantic_channels: tuple[str, ...] = ()
    motion_type: str = ""
    subject: str = ""
    attrs: dict[str, Any] = field(default_factory=dict)
    performer: Motion | None = field(default=None, compare=False, repr=False)

    @property
    def num_views(self) -> int:
        """Number of camera views ``V`` (the length of ``cameras``)."""
        return len(self.cameras)


@dataclass(frozen=True)
class Sample:
    """One frame of a take with its ground truth.

    Attributes:
        take: the take's constant parts.
        index: frame index in the take.
        mattes: ``(V, H, W)`` float32 soft foreground occupancy in [0, 1] (from
            :meth:`Take.sample` with ``stored=True``, a take file's uint8 bytes, value = byte / 255).
        semantic: ``(V, C, H, W)`` float32 semantic channels (or, as the mattes, bytes), or None.
        rgb: ``(V, H, W, 3)`` uint8, or None. labels: ``(V, H, W)`` uint8 part labels, or None.
        imu_orientation: ``(S, 4)``; imu_acceleration, imu_gyro, imu_magnetometer: ``(S, 3)``;
            imu_valid: ``(S,)`` bool (NaN readings where false).
        joints: ``(21, 3)`` TC21 world joint positions, metres (NaN where a rig lacks a joint).
        joint_orientations: ``(21, 4)`` wxyz TC21 world joint frames (the frame the joint's
            children are expressed in), or None when the source has none.
    """

    take: TakeInfo
    index: int
    mattes: np.ndarray
    joints: np.ndarray
    imu_orientation: np.ndarray
    imu_acceleration: np.ndarray
    imu_gyro: np.ndarray
    imu_magnetometer: np.ndarray
    imu_valid: np.ndarray
    semantic: np.ndarray | None = None
    rgb: np.ndarray | None = None
    labels: np.ndarray | None = None
    joint_orientations: np.ndarray | None = None

    def joint_set(self, name: str = "tc17", root_relative: bool = False) -> np.ndarray:
        """``(J, 3)`` joints (m) of the set ``name`` (``tc21``, ``tc17``, ``tc16``): world Z-up, or
        minus the Hips joint when ``root_relative``; raises KeyError for an unknown set."""
        return select_joints(self.joints[None], name, root_relative)[0]


def joint_indices(name: str) -> np.ndarray:
    """Indices into TC21 of the joints of set ``name``."""
    try:
        names = JOINT_SETS[name]
    except KeyError:
        raise KeyError(f"unknown joint set {name!r}; known: {', '.join(JOINT_SETS)}") from None
    return np.array([TC21.index(n) for n in names], dtype=np.int64)


def select_joints(joints: np.ndarray, name: str = "tc17", root_relative: bool = False) -> np.ndarray:
    """The joints of set ``name`` from TC21 joints, optionally root-relative.

    Args:
        joints: ``(..., 21, 3)`` TC21 joint positions (m, world Z-up).
        name: joint set (``tc21``, ``tc17``, ``tc16``).
        root_relative: subtract the Hips joint (of each leading index) from every joint.

    Returns:
        ``(..., J, 3)`` positions of the set's joints, in the set's order.

    Raises:
        KeyError: ``name`` is not a known joint set.
    """
    out = joints[..., joint_indices(name), :]
    if root_relative:
        out = out - joints[..., TC21.index(ROOT_JOINT) : TC21.index(ROOT_JOINT) + 1, :]
    return out


@dataclass(frozen=True)
class Take:
    """A whole take in memory (or memory-mapped): :class:`TakeInfo` plus per-frame arrays.

    Per-frame arrays have the frame count ``T`` as their first axis and the shapes of the
    :class:`Sample` fields after it. Optional channels are None when absent.
    """

    info: TakeInfo
    mattes: np.ndarray
    joints: np.ndarray
    imu_orientation: np.ndarray
    imu_acceleration: np.ndarray
    imu_gyro: np.ndarray
    imu_magnetometer: np.ndarray
    imu_valid: np.ndarray
    semantic: np.ndarray | None = None
    rgb: np.ndarray | None = None
    labels: np.ndarray | None = None
    joint_orientations: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.validate()

    @property
    def num_frames(self) -> int:
        """Number of frames ``T`` (the first axis of every per-frame array)."""
        return int(self.joints.shape[0])

    def validate(self) -> None:
        """Check shapes agree (frame counts, views, sensors); raise InputFormatError naming the array."""
        t, v, s = self.num_frames, self.info.num_views, len(self.info.imu_names)
        expected = {
            "joints": (t, len(TC21), 3),
            "imu_orientation": (t, s, 4),
            "imu_acceleration": (t, s, 3),
            "imu_gyro": (t, s, 3),
            "imu_magnetometer": (t, s, 3),
            "imu_valid": (t, s),
        }
        for name, shape in expected.items():
            got = getattr(self, name).shape
            if got != shape:
                raise InputFormatError(f"take {self.info.name!r}: {name} has shape {got}, expected {shape}")
        if self.joint_orientations is not None and self.joint_orientations.shape != (t, len(TC21), 4):
            raise InputFormatError(
                f"take {self.info.name!r}: joint_orientations has shape {self.joint_orientations.shape}, "
                f"expected {(t, len(TC21), 4)}"
            )
        for name in ("mattes", "semantic", "rgb", "labels"):
            arr = getattr(self, name)
            if arr is None:
                continue
            if arr.shape[:2] != (t, v):
                raise InputFormatError(
                    f"take {self.info.name!r}: {name} has shape {arr.shape}, expected {t} frames x {v} views first"
                )

    def sample(self, t: int, stored: bool = False) -> Sample:
        """Frame ``t`` (0-based) as a :class:`Sample` (memory-mapped arrays are read into
        memory); raises IndexError when ``t`` is outside ``[0, num_frames)``.

        ``stored``: the mattes and semantic channels of a take file read lazily
        (:func:`~synthcap.data.hdf5_take.open_take`) as its uint8 bytes (value = byte / 255:
        what the PVH reads fastest, :class:`~synthcap.vision.frame_hull.FrameHull`), not as
        float32; arrays in memory are given as they are."""
        if not 0 <= t < self.num_frames:
            raise IndexError(f"take {self.info.name!r} has {self.num_frames} frames, asked for frame {t}")
        pick = lambda a: None if a is None else np.asarray(a[t])  # noqa: E731
        image = lambda a: a.stored(t) if stored and hasattr(a, "stored") else pick(a)  # noqa: E731
        return Sample(
            take=self.info,
            index=t,
            mattes=image(self.mattes),
            joints=pick(self.joints),
            imu_orientation=pick(self.imu_orientation),
            imu_acceleration=pick(self.imu_acceleration),
            imu_gyro=pick(self.imu_gyro),
            imu_magnetometer=pick(self.imu_magnetometer),
            imu_valid=pick(self.imu_valid),
            semantic=image(self.semantic),
            rgb=pick(self.rgb),
            labels=pick(self.labels),
            joint_orientations=pick(self.joint_orientations),
        )
