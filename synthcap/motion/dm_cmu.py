"""dm_control CMU trajectories (the HDF5 format of ``dm_control.locomotion.mocap``).

A file holds clips ``<clip_id>/`` with attribute ``dt`` (seconds per step) and
``num_steps``, and per walker ``walkers/walker_<i>/`` datasets of shape ``(values, T)``:
``position`` (3, root body origin, world, metres, Z up), ``quaternion`` (4, root body
orientation, wxyz), ``body_quaternions`` and ``body_positions`` (4 / 3 per body, every
walker body except the root, in the walker model's body order), ``joints`` and more. The
walker's ``model`` attribute names its MJCF (1: ``humanoid_CMU_V2019.xml``, 4:
``humanoid_CMU_V2020.xml``, shipped with dm_control), and its ``scaling/subtree_<k>``
groups rescale body subtrees as ``dm_control.locomotion.mocap.walkers`` does.

The synthcap skeleton has one joint per walker body (same names as the CMU ASF bones, so
:data:`synthcap.motion.joint_sets.CMU_NAME_TABLE` applies), plus an end site at the tip of
each leaf body estimated from its geoms. Joint frames are chosen so that the identity pose
is the walker's zero pose standing upright in the Z-up world (like BVH and ASF rest
poses): a body's MuJoCo frame is ``B = G * Q`` with ``G`` the synthcap joint orientation
and ``Q`` the constant rest orientation in :attr:`CmuWalker.rest_quaternions`.

A corrupted or truncated file, a value of the wrong type, a ``dt`` outside
[:data:`MIN_DT`, :data:`MAX_DT`] s, positions beyond :data:`MAX_POSITION_M` or quaternions
whose norm is off 1 by more than :data:`QUATERNION_NORM_TOLERANCE` raise
:class:`MotionFormatError` naming the file and the dataset.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from synthcap import rotations
from synthcap.errors import InputFormatError, MotionFormatError, SynthcapError
from synthcap.hdf5_input import check_global_heaps
from synthcap.motion.asf_amc import END_SITE_SUFFIX
from synthcap.motion.joint_sets import CMU_NAME_TABLE
from synthcap.motion.skeleton import Motion, Skeleton

__all__ = ["CMU_NAME_TABLE", "CmuWalker", "cmu_walker", "list_clips", "load_dm_cmu"]

WALKER_MODELS = {1: "humanoid_CMU_V2019.xml", 4: "humanoid_CMU_V2020.xml"}
# The walker MJCF is Y up inside; this root rotation stands it up in the Z-up world.
Q_UPRIGHT = rotations.Q_Y_UP_TO_Z_UP
MIN_DT, MAX_DT = 1e-4, 1.0  # seconds per step: 10 kHz to 1 Hz
MAX_POSITION_M = 1e4
QUATERNION_NORM_TOLERANCE = 1e-3
# What h5py / numpy raise on a damaged file or a value of the wrong kind.
_HDF5_ERRORS = (OSError, KeyError, ValueError, TypeError, RuntimeError, AttributeError, IndexError)


@dataclass(frozen=True)
class CmuWalker:
    """dm_control's CMU humanoid as a synthcap skeleton.

    Attributes:
        skeleton: one joint per body (root first, MuJoCo body order), then leaf end sites.
        body_names: the walker's bodies, root first (the first ``len(body_names)`` joints).
        rest_quaternions: ``(len(body_names), 4)`` wxyz: body frame = joint frame * this.
        model_file: the MJCF file it was built from.
    """

    skeleton: Skeleton
    body_names: tuple[str, ...]
    rest_quaternions: np.ndarray
    model_file: Path


@dataclass(frozen=True)
class SubtreeScaling:
    """One ``scaling/subtree_<k>`` entry (see ``dm_control.locomotion.mocap.walkers``)."""

    body_name: str
    parent_length: float
    size_factor: float


def _assets_dir() -> Path:
    """dm_control's walker assets, found without importing dm_control (which loads GL)."""
    spec = importlib.util.find_spec("dm_control")
    if spec is None or not spec.submodule_search_locations:
        raise MotionFormatError("dm_control is not installed; its CMU walker model is needed")
    return Path(list(spec.submodule_search_locations)[0]) / "locomotion" / "walkers" / "assets"


def cmu_walker(model_id: int = 1, scaling: tuple[SubtreeScaling, ...] = ()) -> CmuWalker:
    """Build the skeleton of dm_control's CMU walker ``model_id`` (1: V2019, 4: V2020).

    Args:
        model_id: the walker model (a key of :data:`WALKER_MODELS`).
        scaling: per-subtree scalings applied to the model's bodies first.

    Returns:
        A :class:`CmuWalker`: the skeleton (metres, Z up, CMU ASF bone names) and its frames.

    Raises:
        MotionFormatError: dm_control is not installed.
    """
    import mujoco  # deferred: mujoco is heavy (only the walker model needs it)

    xml = _assets_dir() / WALKER_MODELS[model_id]
    model = mujoco.MjModel.from_xml_path(str(xml))
    names = tuple(model.body(i).name for i in range(1, model.nbody))
    parents = np.asarray(model.body_parentid[1:], dtype=np.int64) - 1
    pos = np.array(model.body_pos[1:], dtype=np.float64)
    quat = np.array(model.body_quat[1:], dtype=np.float64)
    geom_body = np.asarray(model.geom_bodyid, dtype=np.int64) - 1
    geom_pos = np.array(model.geom_pos, dtype=np.float64)
    geom_size = np.array(model.geom_size, dtype=np.float64)
    for sub in scaling:
        _apply_scaling(sub, names, parents, pos, geom_body, geom_pos, geom_size, xml)
    rest = np.empty_like(quat)
    rest[0] = Q_UPRIGHT
    for j in range(1, len(names)):
        rest[j] = rotations.multiply(rest[parents[j]], quat[j])
    offsets = np.zeros_like(pos)
    offsets[1:] = rotations.rotate(rest[parents[1:]], pos[1:])
    tips = _leaf_tips(model, parents, geom_body, geom_pos, geom_size)
    skel_names = list(names)
    skel_parents = list(parents)
    skel_offsets = list(offsets)
    for leaf, tip in tips.items():
        skel_names.append(names[leaf] + END_SITE_SUFFIX)
        skel_parents.append(leaf)
        skel_offsets.append(rotations.rotate(rest[leaf], tip))
    ends = np.arange(len(skel_names)) >= len(names)
    skeleton = Skeleton(tuple(skel_names), np.array(skel_parents), np.array(skel_offsets), ends)
    return CmuWalker(skeleton, names, rest, xml)


def _descendants(parents: np.ndarray, top: int) -> np.ndarray:
    below = np.zeros(len(parents), bool)
    for j in range(len(parents)):  # parents come first
        below[j] = parents[j] >= 0 and (parents[j] == top or below[parents[j]])
    return below


def _apply_scaling(sub, names, parents, pos, geom_body, geom_pos, geom_size, xml) -> None:
    """As ``rescale.rescale_subtree(body.parent, ...)``: every position under the parent."""
    if sub.body_name not in names:
        raise MotionFormatError(f"scaling names body {sub.body_name!r}, which the walker lacks", xml)
    body = names.index(sub.body_name)
    top = int(parents[body])
    factor = sub.parent_length / np.linalg.norm(pos[body]) if sub.parent_length else sub.size_factor
    below = _descendants(parents, top)
    pos[below] *= factor
    in_tree = below[geom_body] | (geom_body == top)
    geom_pos[in_tree] *= factor
    geom_size[in_tree] *= sub.size_factor


def _leaf_tips(model, parents, geom_body, geom_pos, geom_size) -> dict[int, np.ndarray]:
    """Tip of each leaf body in its own frame: the mean over its geoms of their far points."""
    import mujoco  # deferred: mujoco is heavy (only the walker model needs it)

    tips = {}
    leaves = sorted(set(range(len(parents))) - set(parents.tolist()))
    for leaf in leaves:
        far = []
        for g in np.flatnonzero(geom_body == leaf):
            center, size = geom_pos[g], geom_size[g]
            if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
                axis = rotations.rotate(model.geom_quat[g], np.array([0.0, 0.0, size[1] + size[0]]))
                ends = (center + axis, center - axis)
                far.append(max(ends, key=np.linalg.norm))
            else:
                norm = np.linalg.norm(center)
                far.append(center + (center / norm * size[0] if norm > 0 else 0.0))
        if far:
            tips[leaf] = np.mean(far, axis=0)
    return tips


def _open(path: Path):
    import h5py  # deferred: h5py is heavy (motion sources load on the CLI's config path)

    try:
        check_global_heaps(path)
    except InputFormatError as exc:
        raise MotionFormatError(exc.message, path) from None
    try:
        return h5py.File(path, "r")
    except (OSError, FileNotFoundError) as exc:
        raise MotionFormatError(f"cannot open as HDF5: {exc}", path) from None


def _reading(path: Path, read, *args):
    """``read(f, *args)`` on the open file; h5py's errors on damaged data become MotionFormatError."""
    with _open(path) as f:
        try:
            return read(f, *args)
        except SynthcapError:
            raise
        except _HDF5_ERRORS as exc:
            raise MotionFormatError(f"damaged or malformed trajectory file ({type(exc).__name__}: {exc})", path) from None


def list_clips(path: str | Path) -> list[str]:
    """Clip ids in a dm_control CMU trajectory file, sorted (as dm_control's loader does).

    Args:
        path: the ``.h5`` / ``.hdf5`` trajectory file.

    Raises:
        MotionFormatError: the file is unreadable or holds no clip group with ``walkers``.
    """
    import h5py  # deferred: h5py is heavy (motion sources load on the CLI's config path)

    path = Path(path)
    clips = _reading(path, lambda f: sorted(k for k in f.keys() if isinstance(f.get(k), h5py.Group) and "walkers" in f[k]))
    if not clips:
        raise MotionFormatError("no clip groups with 'walkers' in this file (not a dm_control trajectory file?)", path)
    return clips


def _dataset(group, name: str, rows: int, path: Path) -> np.ndarray:
    where = f"{group.name}/{name}"
    if name not in group:
        raise MotionFormatError(f"dataset {where} is missing", path)
    node = group[name]
    if not hasattr(node, "dtype") or node.dtype.kind not in "fiu":
        raise MotionFormatError(f"{where} is not a numeric dataset", path)
    data = np.asarray(node, dtype=np.float64)
    if data.ndim != 2 or data.shape[0] != rows or data.shape[1] < 1:
        raise MotionFormatError(f"dataset {where} has shape {data.shape}, expected ({rows}, num_steps >= 1)", path)
    bad = ~np.all(np.isfinite(data), axis=0)
    if bad.any():
        raise MotionFormatError(f"dataset {where} holds NaN/inf at step {int(np.argmax(bad))}", path)
    return data.T


def _scalar(node, name: str, path: Path, kind: type) -> float | int:
    """Attribute ``name`` of ``node`` as one number of ``kind`` (int or float)."""
    value = np.asarray(_attr(node, name, path))
    if value.size != 1 or value.dtype.kind not in ("iu" if kind is int else "fiu"):
        raise MotionFormatError(f"attribute {name!r} of {node.name} must be one {kind.__name__}, got {value!r}", path)
    return kind(value.reshape(()))


def _check_quaternions(q: np.ndarray, where: str, path: Path) -> None:
    off = np.abs(np.linalg.norm(q, axis=-1) - 1.0)
    if off.max() > QUATERNION_NORM_TOLERANCE:
        step = int(np.unravel_index(np.argmax(off), off.shape)[0])
        raise MotionFormatError(
            f"{where}: quaternion norm {1 + off.max():.6g} at step {step}; expected unit quaternions "
            f"(within {QUATERNION_NORM_TOLERANCE})", path)


def _attr(node, name: str, path: Path):
    if name not in node.attrs:
        raise MotionFormatError(f"attribute {name!r} of {node.name} is missing", path)
    return node.attrs[name]


def _scaling(walker_group, path: Path) -> tuple[SubtreeScaling, ...]:
    if "scaling" not in walker_group:
        return ()
    group = walker_group["scaling"]
    out = []
    for k in range(len(group)):
        key = f"subtree_{k}"
        if key not in group:
            raise MotionFormatError(f"group {group.name}/{key} is missing", path)
        node = group[key]
        name = _attr(node, "body_name", path)
        factors = [float(_scalar(node, k, path, float)) if k in node.attrs else 0.0
                   for k in ("parent_length", "size_factor")]
        if not all(0.0 <= f <= 10.0 for f in factors):
            raise MotionFormatError(f"{node.name}: parent_length and size_factor must lie in [0, 10], got {factors}", path)
        out.append(SubtreeScaling(name.decode() if isinstance(name, bytes) else str(name), *factors))
    return tuple(out)


def load_dm_cmu(path: str | Path, clip_id: str, walker: int = 0) -> Motion:
    """Import one clip of a dm_control CMU trajectory file as a synthcap :class:`Motion`.

    Args:
        path: the ``.h5`` file (e.g. dm_control's ``cmu_2020_*.h5`` or ``test_trajectories.h5``).
        clip_id: the clip group name (see :func:`list_clips`).
        walker: which walker of the clip.

    Returns:
        A Motion at ``1 / dt`` frames per second, metres, Z up, on :func:`cmu_walker`'s skeleton.

    Raises:
        MotionFormatError: a missing clip, group, dataset or attribute, inconsistent frame
            counts or non-finite values; the message names the file and the dataset path.
    """
    path = Path(path)
    body, dt, root_pos, root_quat, body_quat = _reading(path, _read_clip, clip_id, walker, path)
    frames = rotations.normalize(np.concatenate([root_quat[:, None], body_quat], axis=1))
    return Motion(body.skeleton, root_pos, _local_rotations(body, frames), 1.0 / dt, f"{path.name}#{clip_id}")


def _read_clip(f, clip_id: str, walker: int, path: Path):
    """The walker, ``dt`` and the root / body arrays of one clip of the open file ``f``."""
    import h5py  # deferred: h5py is heavy (motion sources load on the CLI's config path)

    if clip_id not in f or not isinstance(f[clip_id], h5py.Group):
        raise MotionFormatError(f"no clip {clip_id!r} (clips: {', '.join(sorted(f.keys()))})", path)
    clip = f[clip_id]
    dt = float(_scalar(clip, "dt", path, float))
    if not MIN_DT <= dt <= MAX_DT:
        raise MotionFormatError(f"attribute dt of /{clip_id} must lie in [{MIN_DT}, {MAX_DT}] s, got {dt}", path)
    key = f"walkers/walker_{walker}"
    if key not in clip or not isinstance(clip[key], h5py.Group):
        raise MotionFormatError(f"group {clip.name}/{key} is missing", path)
    group = clip[key]
    model_id = int(_scalar(group, "model", path, int))
    if model_id not in WALKER_MODELS:
        raise MotionFormatError(
            f"{group.name}: walker model {model_id} is not a known CMU humanoid "
            f"(known: {', '.join(f'{k} = {v}' for k, v in WALKER_MODELS.items())})",
            path,
        )
    body = cmu_walker(model_id, _scaling(group, path))
    n = len(body.body_names)
    root_pos = _dataset(group, "position", 3, path)
    if np.abs(root_pos).max() > MAX_POSITION_M:
        raise MotionFormatError(f"{group.name}/position: |value| > {MAX_POSITION_M:g} m", path)
    root_quat = _dataset(group, "quaternion", 4, path)
    body_quat = _dataset(group, "body_quaternions", 4 * (n - 1), path).reshape(-1, n - 1, 4)
    _check_quaternions(root_quat, f"{group.name}/quaternion", path)
    _check_quaternions(body_quat, f"{group.name}/body_quaternions", path)
    _check_steps(clip, {"position": root_pos, "quaternion": root_quat, "body_quaternions": body_quat}, key, path)
    return body, dt, root_pos, root_quat, body_quat


def _check_steps(clip, data: dict[str, np.ndarray], key: str, path: Path) -> None:
    counts = {name: arr.shape[0] for name, arr in data.items()}
    expected = int(_scalar(clip, "num_steps", path, int)) if "num_steps" in clip.attrs else next(iter(counts.values()))
    wrong = {name: c for name, c in counts.items() if c != expected}
    if wrong:
        listing = ", ".join(f"{clip.name}/{key}/{name}: {c}" for name, c in counts.items())
        raise MotionFormatError(
            f"inconsistent frame counts (num_steps {expected}; {listing}); every dataset needs one column per step",
            path,
        )


def _local_rotations(body: CmuWalker, frames: np.ndarray) -> np.ndarray:
    """Local joint rotations ``(T, J, 4)`` from the body world orientations ``(T, n, 4)``."""
    skel = body.skeleton
    n = len(body.body_names)
    joint_global = rotations.multiply(frames, rotations.conjugate(body.rest_quaternions))
    local = np.zeros((frames.shape[0], skel.num_joints, 4))
    local[..., 0] = 1.0
    local[:, 0] = joint_global[:, 0]
    par = skel.parents[1:n]
    local[:, 1:n] = rotations.multiply(rotations.conjugate(joint_global[:, par]), joint_global[:, 1:n])
    return rotations.normalize(local)
