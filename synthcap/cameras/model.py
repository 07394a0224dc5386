"""Calibrated pinhole camera with TotalCapture's one-coefficient radial distortion.

Frames and units (DESIGN.md): world is Z up, metres. A camera maps a world point to its
camera frame by ``x_cam = R x_world + t`` (OpenCV axes: x right, y down, z forward, so a
point in front of the camera has ``z > 0``). Normalised coordinates ``x = x_cam / z`` are
distorted radially, ``x_d = x (1 + k1 r^2)`` with ``r^2 = x^2 + y^2``, and then mapped to
pixels by ``u = fx x_d + cx``, ``v = fy y_d + cy``.

Pixel-centre convention (the same as OpenCV's ``remap`` and ``projectPoints``): pixel
``(0, 0)`` is the *centre* of the top-left pixel; column ``u`` grows to the right and row
``v`` downwards, and the image covers ``[-0.5, width - 0.5] x [-0.5, height - 0.5]``. The
continuous "edge" coordinate used by OpenGL/MuJoCo is ``u + 0.5``; :meth:`Camera.scaled`
scales that edge coordinate, so ``cx' = (cx + 0.5) s - 0.5``.

Projection and back-projection accept numpy arrays or torch tensors (any float dtype,
any device); both go through one formula (:func:`_project` / :func:`_backproject`), and
:class:`CameraArray` stacks cameras so many points are projected into all views at once.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, NamedTuple, Sequence

import numpy as np

# Points closer than this to the camera plane (metres) count as behind the camera.
MIN_DEPTH = 1e-6
# Newton iterations of the radial undistortion; see undistort_normalized for the accuracy.
UNDISTORT_ITERATIONS = 8
# Tolerance on |R R^T - I| and |det R - 1|: lenient enough for rotations printed with
# about six significant digits, as in real calibration files.
ROTATION_TOLERANCE = 1e-4

Array = Any  # numpy.ndarray or torch.Tensor


class Projection(NamedTuple):
    """Result of projecting points; leading axes as the input (cameras first for arrays).

    pixels: ``(..., 2)`` pixel coordinates ``(u, v)`` (pixel-centre convention).
    depth: ``(...)`` camera-frame ``z`` in metres (the distance along the optical axis).
    in_front: ``(...)`` bool, ``depth > MIN_DEPTH``; pixels of other points are meaningless.
    in_image: ``(...)`` bool, in front and inside ``[-0.5, size - 0.5)`` on both axes.
    """

    pixels: Array
    depth: Array
    in_front: Array
    in_image: Array


def rotation_problem(R: np.ndarray, tolerance: float = ROTATION_TOLERANCE) -> str | None:
    """Why ``R`` is not a proper rotation matrix, if it is not one.

    Args:
        R: the candidate ``(3, 3)`` matrix.
        tolerance: allowed ``|det R - 1|`` and ``max |R R^T - I|``.

    Returns:
        A one-line description of the problem (shape, non-finite entries, determinant,
        orthonormality), or None for a proper rotation.
    """
    R = np.asarray(R, dtype=np.float64)
    if R.shape != (3, 3):
        return f"rotation must be 3x3, got shape {R.shape}"
    if not np.all(np.isfinite(R)):
        return "rotation has non-finite entries"
    det = float(np.linalg.det(R))
    if abs(det - 1.0) > tolerance:
        return f"rotation must have determinant +1, got {det:.6g}"
    off = float(np.abs(R @ R.T - np.eye(3)).max())
    if off > tolerance:
        return f"rotation is not orthonormal: max |R R^T - I| = {off:.3g} (tolerance {tolerance:g})"
    return None


def look_at_extrinsics(
    position: Sequence[float], target: Sequence[float], up: Sequence[float] = (0.0, 0.0, 1.0)
) -> tuple[np.ndarray, np.ndarray]:
    """Extrinsics of a camera at ``position`` looking at ``target``.

    The image's "up" (negative camera y) is the projection of ``up`` onto the image plane.

    Args:
        position: ``(3,)`` optical centre, world Z-up frame, metres.
        target: ``(3,)`` point on the optical axis, world frame, metres.
        up: ``(3,)`` world direction that appears upwards in the image.

    Returns:
        ``(R, t)``: ``(3, 3)`` world-to-camera rotation and ``(3,)`` translation (m), with
        ``x_cam = R x_world + t`` in OpenCV axes.

    Raises:
        ValueError: ``position`` coincides with ``target``, or the viewing direction is
            parallel to ``up``.
    """
    position = np.asarray(position, dtype=np.float64)
    forward = np.asarray(target, dtype=np.float64) - position
    norm = np.linalg.norm(forward)
    if norm < 1e-9:
        raise ValueError(f"camera position {position.tolist()} coincides with its look-at target")
    z = forward / norm
    x = np.cross(z, np.asarray(up, dtype=np.float64))
    if np.linalg.norm(x) < 1e-9:
        raise ValueError(f"viewing direction {z.tolist()} is parallel to the up vector {list(up)}")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ position


def _readonly(a: Any, shape: tuple[int, ...], what: str) -> np.ndarray:
    arr = np.array(a, dtype=np.float64)
    if arr.shape != shape:
        raise ValueError(f"{what} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} has non-finite entries: {arr.tolist()}")
    arr.flags.writeable = False
    return arr


@dataclass(frozen=True, eq=False)
class Camera:
    """One calibrated camera.

    Attributes:
        name: identifier (e.g. ``"cam1"``).
        fx, fy: focal lengths in pixels. cx, cy: principal point in pixels (pixel-centre
            convention, see the module docstring).
        k1: radial distortion on normalised coordinates, ``x_d = x (1 + k1 r^2)``.
        R: ``(3, 3)`` world-to-camera rotation; t: ``(3,)`` translation in metres.
        width, height: image size in pixels.
    """

    name: str
    fx: float
    fy: float
    cx: float
    cy: float
    k1: float
    R: np.ndarray
    t: np.ndarray
    width: int
    height: int

    def __post_init__(self) -> None:
        for field in ("fx", "fy", "cx", "cy", "k1"):
            value = float(getattr(self, field))
            if not np.isfinite(value):
                raise ValueError(f"camera {self.name!r}: {field} must be finite, got {value}")
            object.__setattr__(self, field, value)
        if self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"camera {self.name!r}: focal lengths must be > 0, got {self.fx}, {self.fy}")
        if int(self.width) != self.width or int(self.height) != self.height or self.width < 1 or self.height < 1:
            raise ValueError(f"camera {self.name!r}: image size must be positive integers, got {self.width}x{self.height}")
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        object.__setattr__(self, "R", _readonly(self.R, (3, 3), f"camera {self.name!r}: R"))
        object.__setattr__(self, "t", _readonly(self.t, (3,), f"camera {self.name!r}: t"))
        problem = rotation_problem(self.R)
        if problem:
            raise ValueError(f"camera {self.name!r}: {problem}")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Camera):
            return NotImplemented
        return all(
            np.array_equal(getattr(self, f.name), getattr(other, f.name)) for f in dataclasses.fields(self)
        )

    __hash__ = None  # type: ignore[assignment]  # mutable-looking array fields

    @classmethod
    def look_at(
        cls,
        name: str,
        position: Sequence[float],
        target: Sequence[float],
        *,
        fx: float,
        fy: float,
        cx: float,
        cy: float,
        width: int,
        height: int,
        k1: float = 0.0,
        up: Sequence[float] = (0.0, 0.0, 1.0),
    ) -> "Camera":
        """A camera at ``position`` looking at ``target`` (see :func:`look_at_extrinsics`).

        Args:
            name: the camera's identifier.
            position: ``(3,)`` optical centre, world Z-up frame, metres.
            target: ``(3,)`` look-at point, world frame, metres.
            fx: focal length along x (px); fy: along y (px).
            cx: principal point x (px, pixel-centre convention); cy: y (px).
            width: image width (px); height: image height (px).
            k1: radial distortion on normalised coordinates.
            up: ``(3,)`` world direction that appears upwards in the image.

        Returns:
            The camera.

        Raises:
            ValueError: a degenerate view (see :func:`look_at_extrinsics`) or invalid intrinsics.
        """
        R, t = look_at_extrinsics(position, target, up)
        return cls(name, fx, fy, cx, cy, k1, R, t, width, height)

    @property
    def K(self) -> np.ndarray:
        """``(3, 3)`` intrinsic matrix (pixel-centre convention)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def centre(self) -> np.ndarray:
        """Optical centre in world coordinates (metres), ``-R^T t``."""
        return -self.R.T @ self.t

    @property
    def direction(self) -> np.ndarray:
        """Unit viewing direction (the optical axis, camera +z) in world coordinates."""
        return self.R[2].copy()

    def scaled(self, width: int, height: int) -> "Camera":
        """The same camera rendering at ``width x height`` pixels.

        Focal lengths scale by ``width / self.width`` and ``height / self.height``; the
        principal point scales in edge coordinates (``cx' + 0.5 = (cx + 0.5) s``), so a
        world point's pixel scales the same way. k1 (normalised coordinates) is unchanged.

        Args:
            width: new image width (px).
            height: new image height (px).

        Returns:
            The rescaled camera (same name and extrinsics).
        """
        sx = width / self.width
        sy = height / self.height
        return dataclasses.replace(
            self,
            fx=self.fx * sx,
            fy=self.fy * sy,
            cx=(self.cx + 0.5) * sx - 0.5,
            cy=(self.cy + 0.5) * sy - 0.5,
            width=width,
            height=height,
        )

    def in_world(self, rotation: np.ndarray) -> "Camera":
        """The same camera in a world whose coordinates are ``x' = rotation @ x``.

        ``R' = R rotation^T``; ``t`` and the intrinsics are unchanged (the optical centre moves
        with the world).

        Args:
            rotation: ``(3, 3)`` proper rotation of the world frame, e.g.
                ``rotations.Y_UP_TO_Z_UP`` to carry a Y-up calibration into synthcap's Z-up world.

        Returns:
            The camera in the new world frame.

        Raises:
            ValueError: the resulting ``R`` is not a proper rotation.
        """
        return dataclasses.replace(self, R=np.asarray(self.R) @ np.asarray(rotation, dtype=np.float64).T)

    def project(self, points: Array, distort: bool = True) -> Projection:
        """Project world points to pixels.

        Args:
            points: ``(..., 3)`` world points (Z-up, metres), numpy array or torch tensor.
            distort: apply the radial distortion ``k1``.

        Returns:
            A :class:`Projection` with leading axes ``(...)``, of the kind, dtype and device of
            ``points``.
        """
        proj = CameraArray.from_cameras([self]).project(points, distort)
        return Projection(*(a[0] for a in proj))

    def backproject(self, pixels: Array, depth: Array, distort: bool = True) -> Array:
        """World points at camera-frame depth behind pixels; inverse of :meth:`project`.

        Args:
            pixels: ``(..., 2)`` pixel coordinates ``(u, v)`` (pixel-centre convention), numpy or
                torch.
            depth: ``(...)`` camera-frame ``z`` (m) of each point.
            distort: the pixels are distorted (undistorted first; see
                :func:`undistort_normalized` for the accuracy).

        Returns:
            ``(..., 3)`` world points (Z-up, metres), of the kind of ``pixels``.
        """
        return CameraArray.from_cameras([self]).backproject(pixels[None], depth[None], distort)[0]


@dataclass(frozen=True, eq=False)
class CameraArray:
    """Stacked parameters of ``C`` cameras, for projecting points into all views at once.

    Arrays have the camera on the first axis: ``R (C, 3, 3)``, ``t (C, 3)``, ``fx, fy, cx,
    cy, k1, width, height (C,)``. Build it with :meth:`from_cameras`.
    """

    names: tuple[str, ...]
    R: np.ndarray
    t: np.ndarray
    fx: np.ndarray
    fy: np.ndarray
    cx: np.ndarray
    cy: np.ndarray
    k1: np.ndarray
    width: np.ndarray
    height: np.ndarray

    @classmethod
    def from_cameras(cls, cameras: Sequence[Camera]) -> "CameraArray":
        """Stack cameras, in order.

        Args:
            cameras: one or more cameras.

        Returns:
            The array of ``C = len(cameras)`` cameras.

        Raises:
            ValueError: ``cameras`` is empty.
        """
        if not cameras:
            raise ValueError("CameraArray needs at least one camera")

        def stack(attr: str, dtype: type = np.float64) -> np.ndarray:
            return np.array([getattr(c, attr) for c in cameras], dtype=dtype)

        return cls(
            names=tuple(c.name for c in cameras),
            R=stack("R"),
            t=stack("t"),
            fx=stack("fx"),
            fy=stack("fy"),
            cx=stack("cx"),
            cy=stack("cy"),
            k1=stack("k1"),
            width=stack("width", np.int64),
            height=stack("height", np.int64),
        )

    def __len__(self) -> int:
        return len(self.names)

    def __getitem__(self, i: int) -> Camera:
        return Camera(
            self.names[i], self.fx[i], self.fy[i], self.cx[i], self.cy[i], self.k1[i],
            self.R[i], self.t[i], int(self.width[i]), int(self.height[i]),
        )

    @property
    def centres(self) -> np.ndarray:
        """``(C, 3)`` optical centres in world coordinates (metres)."""
        return -np.einsum("cji,cj->ci", self.R, self.t)

    def project(self, points: Array, distort: bool = True) -> Projection:
        """Project world points into every camera.

        Args:
            points: ``(..., 3)`` world points (Z-up, metres), numpy array or torch tensor.
            distort: apply each camera's radial distortion.

        Returns:
            A :class:`Projection` with leading axes ``(C, ...)``, of the kind, dtype and device of
            ``points``.
        """
        lead = tuple(points.shape[:-1])
        flat = points.reshape(-1, 3)
        p = _Params(self, flat)
        pixels, depth, in_front = _project(p, flat, distort)
        u, v = pixels[..., 0], pixels[..., 1]
        in_image = in_front & (u >= -0.5) & (v >= -0.5) & (u < p.width - 0.5) & (v < p.height - 0.5)
        C = len(self)
        return Projection(
            pixels.reshape((C,) + lead + (2,)),
            depth.reshape((C,) + lead),
            in_front.reshape((C,) + lead),
            in_image.reshape((C,) + lead),
        )

    def backproject(self, pixels: Array, depth: Array, distort: bool = True) -> Array:
        """World points at camera-frame depths behind pixels of each camera.

        Args:
            pixels: ``(C, ..., 2)`` pixel coordinates ``(u, v)`` per camera (pixel-centre
                convention), numpy or torch.
            depth: ``(C, ...)`` camera-frame ``z`` (m).
            distort: the pixels are distorted (undistorted first).

        Returns:
            ``(C, ..., 3)`` world points (Z-up, metres), of the kind of ``pixels``.
        """
        shape = tuple(pixels.shape[:-1])
        C = len(self)
        flat_px = pixels.reshape(C, -1, 2)
        flat_z = depth.reshape(C, -1)
        world = _backproject(_Params(self, flat_px), flat_px, flat_z, distort)
        return world.reshape(shape + (3,))


class _Params:
    """Camera parameters as arrays of the same kind/dtype/device as ``like``, shaped to
    broadcast against ``(C, N)`` point arrays."""

    def __init__(self, cams: CameraArray, like: Array):
        self.is_torch = type(like).__module__.startswith("torch")
        conv = self._torch_converter(like) if self.is_torch else (lambda a: a.astype(like.dtype, copy=False))
        if not self.is_torch and not np.issubdtype(like.dtype, np.floating):
            conv = lambda a: a.astype(np.float64)  # noqa: E731 -- integer input points
        self.R = conv(cams.R)
        self.t = conv(cams.t)[:, None, :]
        self.fx, self.fy, self.cx, self.cy, self.k1, self.width, self.height = (
            conv(a.astype(np.float64))[:, None]
            for a in (cams.fx, cams.fy, cams.cx, cams.cy, cams.k1, cams.width, cams.height)
        )

    @staticmethod
    def _torch_converter(like: Array):
        import torch  # deferred: torch is heavy (only torch inputs get here)

        dtype = like.dtype if like.dtype.is_floating_point else torch.float64
        return lambda a: torch.as_tensor(a, dtype=dtype, device=like.device)

    def where(self, mask: Array, a: Array, b: float) -> Array:
        if self.is_torch:
            import torch  # deferred: torch is heavy (only torch inputs get here)

            return torch.where(mask, a, torch.as_tensor(b, dtype=a.dtype, device=a.device))
        return np.where(mask, a, b)

    def stack(self, arrays: Sequence[Array]) -> Array:
        if self.is_torch:
            import torch  # deferred: torch is heavy (only torch inputs get here)

            return torch.stack(list(arrays), dim=-1)
        return np.stack(arrays, axis=-1)


def _radial_factor(x: Array, y: Array, k1: Array) -> Array:
    return 1.0 + k1 * (x * x + y * y)


def _undistort_scale(xd: Array, yd: Array, k1: Array) -> Array:
    """Factor ``s`` with ``x = s x_d`` undoing ``x_d = x (1 + k1 r^2)``.

    Solves ``r + k1 r^3 = r_d`` for the undistorted radius by Newton's method started at
    ``r = r_d``; then ``s = 1 / (1 + k1 r^2)``. Within the monotonic range of the
    distortion (``r < 1 / sqrt(-3 k1)`` when ``k1 < 0``; everywhere when ``k1 >= 0``) the
    residual after UNDISTORT_ITERATIONS iterations is below 1e-12 in normalised
    coordinates for |k1| r^2 <= 0.2 (measured in tests/test_cameras.py).
    """
    rd = (xd * xd + yd * yd) ** 0.5
    r = rd
    for _ in range(UNDISTORT_ITERATIONS):
        r2 = r * r
        r = r - (r + k1 * r2 * r - rd) / (1.0 + 3.0 * k1 * r2)
    return 1.0 / (1.0 + k1 * r * r)


def distort_normalized(xy: np.ndarray, k1: float) -> np.ndarray:
    """Apply ``x_d = x (1 + k1 r^2)`` to normalised (camera-frame ``x / z``) coordinates.

    Args:
        xy: ``(..., 2)`` undistorted normalised coordinates.
        k1: the radial coefficient.

    Returns:
        ``(..., 2)`` float64 distorted normalised coordinates.
    """
    xy = np.asarray(xy, dtype=np.float64)
    return xy * _radial_factor(xy[..., 0], xy[..., 1], k1)[..., None]


def undistort_normalized(xy_d: np.ndarray, k1: float) -> np.ndarray:
    """Invert :func:`distort_normalized` (Newton on the radius; see :func:`_undistort_scale` for
    the range and accuracy).

    Args:
        xy_d: ``(..., 2)`` distorted normalised coordinates.
        k1: the radial coefficient.

    Returns:
        ``(..., 2)`` float64 undistorted normalised coordinates.
    """
    xy_d = np.asarray(xy_d, dtype=np.float64)
    return xy_d * _undistort_scale(xy_d[..., 0], xy_d[..., 1], k1)[..., None]


def _project(p: _Params, points: Array, distort: bool) -> tuple[Array, Array, Array]:
    """The projection formula: ``points (N, 3)`` -> pixels ``(C, N, 2)``, depth, in-front."""
    C = p.R.shape[0]
    # One (3C, 3) x (3, N) product: much faster than a broadcast (C, N, 3) matmul.
    x_cam = (p.R.reshape(3 * C, 3) @ points.T + p.t.reshape(3 * C, 1)).reshape(C, 3, -1)
    z = x_cam[:, 2]
    in_front = z > MIN_DEPTH
    inv_z = 1.0 / p.where(in_front, z, 1.0)
    x = x_cam[:, 0] * inv_z
    y = x_cam[:, 1] * inv_z
    if distort:
        s = _radial_factor(x, y, p.k1)
        x, y = x * s, y * s
    return p.stack([p.fx * x + p.cx, p.fy * y + p.cy]), z, in_front


def _backproject(p: _Params, pixels: Array, depth: Array, distort: bool) -> Array:
    """The back-projection formula: pixels ``(C, N, 2)``, depth ``(C, N)`` -> world ``(C, N, 3)``."""
    x = (pixels[..., 0] - p.cx) / p.fx
    y = (pixels[..., 1] - p.cy) / p.fy
    if distort:
        s = _undistort_scale(x, y, p.k1)
        x, y = x * s, y * s
    x_cam = p.stack([x * depth, y * depth, depth])
    return (x_cam - p.t) @ p.R
