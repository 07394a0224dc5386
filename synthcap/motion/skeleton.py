"""The one motion type every importer produces: a :class:`Skeleton` and a :class:`Motion`.

Conventions (DESIGN.md): metres, Z up, wxyz quaternions. Joints are ordered so that every
parent comes before its children (index 0 is the root). End sites of a file are leaf
joints of the skeleton (``is_end_site`` true); their rotations are identity and they carry
no degrees of freedom in the humanoid, but they give segments their extent (toe tips, head
top).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from synthcap import rotations
from synthcap.errors import MotionFormatError


@dataclass(frozen=True)
class Skeleton:
    """A kinematic tree in its rest pose.

    Attributes:
        names: joint names, unique, parents before children, root first.
        parents: parent index per joint, ``-1`` for the root.
        offsets: ``(J, 3)`` rest offset of each joint from its parent, in the parent's
            frame, metres. The root's offset is its rest position in the world.
        is_end_site: ``(J,)`` bool, true for leaves that stand for a file's End Site.
    """

    names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    is_end_site: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        names = tuple(self.names)
        parents = np.asarray(self.parents, dtype=np.int64)
        offsets = np.asarray(self.offsets, dtype=np.float64)
        n = len(names)
        ends = np.zeros(n, bool) if self.is_end_site is None else np.asarray(self.is_end_site, bool)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "parents", parents)
        object.__setattr__(self, "offsets", offsets)
        object.__setattr__(self, "is_end_site", ends)
        if len(set(names)) != n:
            dupes = sorted({x for x in names if names.count(x) > 1})
            raise MotionFormatError(f"skeleton joint names must be unique, repeated: {dupes}")
        if parents.shape != (n,) or offsets.shape != (n, 3) or ends.shape != (n,):
            raise MotionFormatError(
                f"skeleton arrays disagree: {n} names, parents {parents.shape}, "
                f"offsets {offsets.shape} (expected ({n}, 3)), is_end_site {ends.shape}"
            )
        if n == 0 or parents[0] != -1:
            raise MotionFormatError("skeleton must have a root at index 0 with parent -1")
        for j in range(1, n):
            if not 0 <= parents[j] < j:
                raise MotionFormatError(
                    f"joint {names[j]!r} (index {j}) has parent {parents[j]}: parents must come first"
                )
        if not np.all(np.isfinite(offsets)):
            raise MotionFormatError("skeleton offsets contain NaN or infinite values")

    @property
    def num_joints(self) -> int:
        """J, End Sites included."""
        return len(self.names)

    def index(self, name: str) -> int:
        """Index of joint ``name``; raises ``KeyError`` naming the known joints."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"joint {name!r} not in skeleton (joints: {', '.join(self.names)})") from None

    def children(self, j: int) -> list[int]:
        """Indices of the joints whose parent is joint ``j``."""
        return [int(c) for c in np.flatnonzero(self.parents == j)]

    def rest_positions(self) -> np.ndarray:
        """``(J, 3)`` world positions of the joints in the rest pose (identity rotations)."""
        pos = np.zeros((self.num_joints, 3))
        pos[0] = self.offsets[0]
        for j in range(1, self.num_joints):
            pos[j] = pos[self.parents[j]] + self.offsets[j]
        return pos

    def height(self) -> float:
        """Vertical extent (metres) of the rest pose along world Z."""
        z = self.rest_positions()[:, 2]
        return float(z.max() - z.min())

    def scaled(self, factor: float) -> "Skeleton":
        """The skeleton with every offset (the root's rest position too) times ``factor``."""
        return Skeleton(self.names, self.parents, self.offsets * factor, self.is_end_site)


@dataclass(frozen=True)
class Motion:
    """Per-frame pose of a skeleton.

    Attributes:
        skeleton: the kinematic tree.
        root_positions: ``(T, 3)`` world position of the root joint per frame, metres.
        rotations: ``(T, J, 4)`` local rotation of each joint relative to its parent's
            frame, unit wxyz quaternions. The root's is its world orientation.
        fps: frames per second.
        name: where the motion came from (file name or generator), for messages.
    """

    skeleton: Skeleton
    root_positions: np.ndarray
    rotations: np.ndarray
    fps: float
    name: str = ""

    def __post_init__(self) -> None:
        pos = np.asarray(self.root_positions, dtype=np.float64)
        rot = np.asarray(self.rotations, dtype=np.float64)
        object.__setattr__(self, "root_positions", pos)
        object.__setattr__(self, "rotations", rot)
        j = self.skeleton.num_joints
        where = f"motion {self.name!r}: " if self.name else ""
        if pos.ndim != 2 or pos.shape[1] != 3:
            raise MotionFormatError(f"{where}root_positions must be (T, 3), got {pos.shape}")
        if rot.shape != (pos.shape[0], j, 4):
            raise MotionFormatError(
                f"{where}rotations must be ({pos.shape[0]}, {j}, 4) to match {pos.shape[0]} frames "
                f"and {j} joints, got {rot.shape}"
            )
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise MotionFormatError(f"{where}frame rate must be positive, got {self.fps}")
        for arr, what in ((pos, "root positions"), (rot, "rotations")):
            bad = ~np.all(np.isfinite(arr.reshape(arr.shape[0], -1)), axis=1)
            if bad.any():
                raise MotionFormatError(f"{where}{what} contain NaN/inf at frame {int(np.argmax(bad))}")
        norms = np.linalg.norm(rot, axis=-1)
        if np.any(np.abs(norms - 1.0) > 1e-6):
            raise MotionFormatError(f"{where}rotations must be unit quaternions (max |q|-1 = {np.abs(norms - 1).max():.3g})")

    @property
    def num_frames(self) -> int:
        """T."""
        return int(self.root_positions.shape[0])

    @property
    def duration(self) -> float:
        """Seconds from the first to one frame past the last."""
        return self.num_frames / self.fps

    def frames(self, start: int, stop: int | None = None) -> "Motion":
        """The frames from ``start`` up to ``stop`` (exclusive; None: to the end) as a new Motion."""
        sl = slice(start, stop)
        return Motion(self.skeleton, self.root_positions[sl], self.rotations[sl], self.fps, self.name)

    def global_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """Forward kinematics in numpy: world positions ``(T, J, 3)`` and orientations ``(T, J, 4)``."""
        return forward_kinematics(self.skeleton, self.root_positions, self.rotations)

    def joint_positions(self) -> np.ndarray:
        """``(T, J, 3)`` world joint positions, metres."""
        return self.global_transforms()[0]


def forward_kinematics(
    skeleton: Skeleton, root_positions: np.ndarray, local_rotations: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Forward kinematics of a skeleton, vectorised over frames.

    Args:
        skeleton: the tree; offsets in metres in the parent frame.
        root_positions: ``(T, 3)`` world root positions.
        local_rotations: ``(T, J, 4)`` wxyz local rotations.

    Returns:
        ``(positions (T, J, 3), orientations (T, J, 4))`` in the world frame. A joint's
        orientation is the frame its children's offsets are expressed in.
    """
    t = local_rotations.shape[0]
    n = skeleton.num_joints
    pos = np.empty((t, n, 3))
    glob = np.empty((t, n, 4))
    pos[:, 0] = root_positions
    glob[:, 0] = local_rotations[:, 0]
    for j in range(1, n):
        p = skeleton.parents[j]
        pos[:, j] = pos[:, p] + rotations.rotate(glob[:, p], skeleton.offsets[j])
        glob[:, j] = rotations.multiply(glob[:, p], local_rotations[:, j])
    return pos, glob
