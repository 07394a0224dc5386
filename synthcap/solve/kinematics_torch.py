"""Batched, differentiable forward kinematics of the TC21 body in torch.

The solver works on a :class:`Tc21Body`: the 21 TotalCapture joints of any rig (reached
through its name table), with offsets taken from the rig's rest pose. In every skeleton's
rest pose (identity local rotations) all joint frames are aligned with the world, so the
offset of a TC21 joint from its TC21 parent, in the parent's frame, is the difference of
their rest positions, and a rig segment's frame equals the frame of the TC21 joint standing
for it. Units: metres; rotations are 3x3 matrices (column-vector convention, local ->
parent), rotation vectors in radians.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from synthcap import rotations
from synthcap.motion.joint_sets import TC21, TC21_PARENTS, find_name_table
from synthcap.motion.skeleton import Motion, Skeleton


@dataclass(frozen=True)
class Tc21Body:
    """The TC21 kinematic tree of one performer.

    Attributes:
        offsets: ``(21, 3)`` offset of each TC21 joint from its TC21 parent in the parent's
            frame, metres (the root's: its rest position).
        rig_indices: ``(21,)`` index in the source skeleton of each TC21 joint.
    """

    offsets: np.ndarray
    rig_indices: np.ndarray

    @classmethod
    def from_skeleton(cls, skeleton: Skeleton) -> "Tc21Body":
        """The TC21 body of ``skeleton`` through its name table. A TC21 joint the table leaves
        out (e.g. Spine2 on CMU rigs) sits on its TC21 parent (zero offset) and turns with it.

        Raises NameTableError when the skeleton has no table or its table lacks the root."""
        table = find_name_table(skeleton.names)
        idx = np.empty(NUM_JOINTS, dtype=np.int64)
        for j, name in enumerate(TC21):
            src = table.targets.get(name)
            if src in skeleton.names:
                idx[j] = skeleton.names.index(src)
            elif j == 0:
                table.source(name)  # raises, naming the rig
                raise AssertionError("unreachable")
            else:
                idx[j] = idx[TC21_PARENTS[j]]
        rest = skeleton.rest_positions()[idx]
        parents = np.asarray(TC21_PARENTS)
        offsets = rest - np.where(parents[:, None] >= 0, rest[np.maximum(parents, 0)], 0.0)
        return cls(offsets, idx)

    def motion_joints(self, motion: Motion) -> np.ndarray:
        """``(T, 21, 3)`` world TC21 joint positions, metres, of ``motion``, a motion of the source rig (numpy FK)."""
        return motion.joint_positions()[:, self.rig_indices]

    def motion_local_rotations(self, motion: Motion) -> np.ndarray:
        """``(T, 21, 4)`` wxyz local rotations of the TC21 joints of ``motion`` (a motion of the
        source rig) relative to their TC21 parents (equal to the rig's own where the rig has no
        joints in between; the root's: root -> world), canonical (w >= 0).
        """
        glob = motion.global_transforms()[1][:, self.rig_indices]
        out = glob.copy()
        par = np.asarray(TC21_PARENTS)
        out[:, 1:] = rotations.multiply(rotations.conjugate(glob[:, par[1:]]), glob[:, 1:])
        return rotations.canonical(out)


NUM_JOINTS = len(TC21)


def skew(v: torch.Tensor) -> torch.Tensor:
    """``(..., 3)`` -> ``(..., 3, 3)`` cross-product matrices (finite ``v``: one product with the
    constant basis instead of nine slices and a stack; the same numbers)."""
    return (v @ torch.as_tensor(_SKEW_BASIS, dtype=v.dtype, device=v.device)).reshape(v.shape + (3,))


# [x, y, z] @ _SKEW_BASIS = [0, -z, y, z, 0, -x, -y, x, 0]
_SKEW_BASIS = np.array([[0, 0, 0, 0, 0, -1, 0, 1, 0], [0, 0, 1, 0, 0, 0, -1, 0, 0], [0, -1, 0, 1, 0, 0, 0, 0, 0]], np.float64)


def exp_map(v: torch.Tensor) -> torch.Tensor:
    """Rodrigues: rotation vectors ``v`` ``(..., 3)`` (radians) -> rotation matrices ``(..., 3, 3)``,
    smooth (Taylor series) at zero so autograd Jacobians stay finite.
    """
    a2 = (v * v).sum(-1, keepdim=True)[..., None]
    small = a2 < 1e-8
    a = torch.sqrt(torch.where(small, torch.ones_like(a2), a2))
    s = torch.where(small, 1.0 - a2 / 6.0, torch.sin(a) / a)
    c = torch.where(small, 0.5 - a2 / 24.0, (1.0 - torch.cos(a)) / torch.where(small, torch.ones_like(a2), a2))
    k = skew(v)
    eye = torch.eye(3, dtype=v.dtype, device=v.device).expand(k.shape)
    return eye + s * k + c * (k @ k)


def forward_kinematics(offsets: torch.Tensor, root: torch.Tensor, local: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """TC21 forward kinematics.

    Args:
        offsets: ``(21, 3)`` metres, parent frame.
        root: ``(..., 3)`` world root position.
        local: ``(..., 21, 3, 3)`` local rotations (the root's is its world orientation).

    Returns:
        world positions ``(..., 21, 3)`` and orientations ``(..., 21, 3, 3)``.
    """
    glob = [local[..., 0, :, :]]
    for j in range(1, NUM_JOINTS):
        glob.append(glob[TC21_PARENTS[j]] @ local[..., j, :, :])
    glob = torch.stack(glob, dim=-3)
    # Each bone's world vector G_parent(j) offset_j, summed over every joint's chain: three ops
    # instead of a Python step per joint (the solver's FK runs on one frame at a time).
    bones = (glob[..., _PARENTS, :, :] @ offsets[1:, :, None])[..., 0]          # (..., 20, 3)
    chain = torch.as_tensor(_CHAINS, dtype=bones.dtype, device=bones.device)     # (21, 20)
    return root[..., None, :] + chain @ bones, glob


_PARENTS = list(TC21_PARENTS[1:])


def right_jacobian(v: torch.Tensor) -> torch.Tensor:
    """Right Jacobian ``(..., 3, 3)`` of the exponential map at rotation vectors ``v`` ``(..., 3)``
    (radians): d exp(v) = exp(v) [J_r(v) dv]_x.
    """
    a2 = (v * v).sum(-1, keepdim=True)[..., None]
    small = a2 < 1e-8
    safe = torch.where(small, torch.ones_like(a2), a2)
    a = torch.sqrt(safe)
    b = torch.where(small, 0.5 - a2 / 24.0, (1.0 - torch.cos(a)) / safe)
    c = torch.where(small, 1.0 / 6.0 - a2 / 120.0, (a - torch.sin(a)) / (safe * a))
    k = skew(v)
    eye = torch.eye(3, dtype=v.dtype, device=v.device).expand(k.shape)
    return eye - b * k + c * (k @ k)


def ancestor_mask() -> np.ndarray:
    """``(21, 21)`` bool, ``[k, j]`` true when TC21 joint j is k or one of its ancestors."""
    mask = np.eye(NUM_JOINTS, dtype=bool)
    for k in range(1, NUM_JOINTS):
        mask[k] |= mask[TC21_PARENTS[k]]
    return mask


# [k, j - 1]: the bone ending at joint j (> 0) lies on the chain from the root to joint k.
_CHAINS = ancestor_mask()[:, 1:].astype(np.float64)
