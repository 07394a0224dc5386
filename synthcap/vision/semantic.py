"""The semantic channel: 2D joint beliefs -> the paper's label image (Eq. 2) -> PVH channels.

Label image (Eq. 2): ``M(x, y) = argmax_j m_j(x, y)`` over the J joint belief maps, with
its confidence ``C(x, y) = max_j m_j(x, y)`` (:func:`label_image`).

How M becomes a PVH channel is not specified by the paper beyond "the intersection of the
semantic 2D joint heat maps" (Sec. 4.5.1). The PVH multiplies a channel over views
(Eq. 7), so a channel must be a per-pixel *occupancy-like* value in [0, 1] whose product
is meaningful. :func:`semantic_channels` offers five modes; the ablation (a later issue)
decides, with ``groups`` as the default:

- ``label`` (the paper's single channel): ``(M + 1) / J`` where ``C >= threshold``, else 0.
  Product over views is non-zero only where every view sees some joint belief (an
  intersection of the joint regions, as in Sec. 4.5.1), and where the views agree on joint
  j it equals ``((j + 1) / J)^V``, so the value codes the label for the convnet. Weakness:
  the product of *different* labels is not a label (views that disagree give an arbitrary
  value), and the code depends on the joint order. Confidence only gates (it does not
  scale) the value, so the code stays readable.
- ``groups`` (per joint-group, 5 channels: head/torso, left arm, right arm, left leg,
  right leg): each the max belief of its group's joints. The product is a proper
  per-group probabilistic hull: occupied where every view believes that group is there.
  Robust to confusions *within* a group (elbow vs wrist) and to the joint order; but a
  left/right swap in one view moves the arm (leg) beliefs to the other side there, which
  empties both arm (leg) channels of the product.
- ``limbs`` (3 channels: head/torso, arms, legs): ``groups`` without the sides, so
  left/right swaps cost nothing; the convnet must tell left from right by itself.
- ``per_joint`` (J channels): the belief maps themselves; the product is a 3D heat map per
  joint. Most information, J times the memory and PVH cost.
- ``confidence`` (1 channel): ``C``, label-agnostic: the intersection of all belief support.

**Missing joints** (``missing``). The product over views has a trap: a joint that one
view does not detect (occluded, or a detector miss) has zero belief there, which zeroes
that joint's channel in every voxel, whatever the other views say. ``missing="zero"``
keeps this literal behaviour; ``missing="abstain"`` (``groups``, ``limbs``, ``per_joint``)
makes a view abstain instead (channel 1 over the whole view, the PVH's neutral factor,
as for voxels a view does not see) for each joint whose belief peak in that view is below
``threshold``, and for a group as soon as one of its joints is missing there. If every
view abstains the channel carries no information (1 everywhere); the matte channel still
bounds the body. Measured on the walking humanoid (5 frames, 8 views, 2 m 30^3 PVH at the
root, ``openpose_like`` detector, total PVH mass of the 5 group channels relative to the
perfect detector): ``zero`` keeps 1-5 %, ``abstain`` 8-25 % (the rest is lost to jitter,
confidence < 1 raised to the 8th power, and swaps); the arm channels' centroids are then
40-95 mm from their joints' mean instead of 250-300 mm.

Two implementations with identical results: :func:`semantic_channels` from dense belief
maps ``(V, J, H, W)`` (the reference, and the path for real dense heat maps), and
:func:`semantic_channels_from_detections`, which draws the peaks straight into the
channels inside each Gaussian's window (no ``(V, J, H, W)`` array; the fast path for the
simulator and OpenPose keypoints). Output ``(V, C, H, W)`` float32, the PVH's layout.
Cost for 8 views at 480 x 270, TC17 (``scripts/bench_vision.py``, this 2-core machine):
detector 0.5-1.7 ms, fast channels 3-5 ms (``groups``/``limbs``) and 7-9 ms (``label``),
7-12x faster than the dense reference.
"""

from __future__ import annotations

from typing import Literal, Sequence

import numpy as np

from synthcap.errors import ConfigError
from synthcap.vision.detector2d import Detections2D, belief_maps, gaussian_windows

Mode = Literal["label", "groups", "limbs", "per_joint", "confidence"]
MODES = ("label", "groups", "limbs", "per_joint", "confidence")
Missing = Literal["zero", "abstain"]
MISSING = ("zero", "abstain")
GROUPS = ("head_torso", "left_arm", "right_arm", "left_leg", "right_leg")
LIMBS = ("head_torso", "arms", "legs")
GROUPINGS: dict[str, tuple[str, ...]] = {"groups": GROUPS, "limbs": LIMBS}
_LIMB_OF_GROUP = np.array([0, 1, 1, 2, 2])
DEFAULT_THRESHOLD = 0.1
_LEG_WORDS = ("UpLeg", "Leg", "Foot", "Hip", "Knee", "Ankle", "Toe", "Heel")


def joint_group(name: str) -> int:
    """The index into :data:`GROUPS` of a joint ``name`` (TC21 names; the side from the
    Left/Right prefix, the leg from its name; anything else: 0, head_torso).
    """
    for side, offset in (("Left", 1), ("Right", 2)):
        if name.startswith(side):
            return offset + (2 if name[len(side):].startswith(_LEG_WORDS) else 0)
    return 0


def joint_groups(joint_names: Sequence[str], grouping: str = "groups") -> np.ndarray:
    """``(J,)`` int64 index of each of ``joint_names`` into ``GROUPINGS[grouping]`` (``grouping``
    ``"groups"``: :data:`GROUPS`, ``"limbs"``: the side-free :data:`LIMBS`).
    """
    groups = np.array([joint_group(n) for n in joint_names], dtype=np.int64)
    return _LIMB_OF_GROUP[groups] if grouping == "limbs" else groups


def channel_names(mode: Mode, joint_names: Sequence[str]) -> tuple[str, ...]:
    """The names of the ``C`` channels that ``mode`` produces for ``joint_names`` (for file
    metadata): the groups, the limbs, the joints (``per_joint``) or the mode's own name.

    Raises:
        ConfigError: an unknown mode.
    """
    _check_mode(mode)
    if mode in GROUPINGS:
        return GROUPINGS[mode]
    return tuple(joint_names) if mode == "per_joint" else (mode,)


def num_channels(mode: Mode, num_joints: int) -> int:
    """``C`` for ``mode`` and ``num_joints`` joints."""
    return len(channel_names(mode, ("",) * num_joints))


def _check_mode(mode: str, missing: str = "zero") -> None:
    if mode not in MODES:
        raise ConfigError(f"semantic channel mode must be one of {MODES}, got {mode!r}")
    check_missing(mode, missing)


def check_missing(mode: str, missing: str, where: str = "semantic channels") -> None:
    """ConfigError (prefixed by ``where``) unless ``missing`` is a rule that ``mode`` takes."""
    if missing not in MISSING:
        raise ConfigError(f"{where}: the missing-joint rule must be one of {MISSING}, got {missing!r}")
    if missing == "abstain" and mode not in ("groups", "limbs", "per_joint"):
        raise ConfigError(f"{where}: missing='abstain' applies to the groups, limbs and per_joint modes, not {mode!r}")


def _abstain(channels: np.ndarray, joint_peaks: np.ndarray, mode: str, threshold: float,
             joint_names: Sequence[str]) -> np.ndarray:
    """Set to 1 the channels of views that miss a joint (peak ``(V, J)`` below threshold)."""
    channels[_missing_channels(joint_peaks, mode, threshold, joint_names)] = 1.0
    return channels


def _missing_channels(joint_peaks: np.ndarray, mode: str, threshold: float, joint_names: Sequence[str]) -> np.ndarray:
    """``(V, C)`` the channels a view abstains in: a joint (a group with one joint) whose
    peak ``(V, J)`` is below threshold."""
    missing = joint_peaks < threshold
    if mode in GROUPINGS:
        groups = joint_groups(joint_names, mode)
        missing = np.stack([missing[:, groups == g].any(axis=1) for g in range(len(GROUPINGS[mode]))], axis=1)
    return missing


def label_image(belief: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 2: beliefs ``belief`` ``(..., J, H, W)`` -> label ``M`` ``(..., H, W)`` int64 (argmax,
    the first joint on ties) and confidence ``C`` ``(..., H, W)`` (the max, ``belief``'s dtype).
    """
    return belief.argmax(axis=-3), belief.max(axis=-3)


def _label_channel(label: np.ndarray, conf: np.ndarray, J: int, threshold: float) -> np.ndarray:
    return np.where(conf >= threshold, (label + 1).astype(np.float32) / np.float32(J), np.float32(0.0))


def semantic_channels(belief_maps: np.ndarray, mode: Mode = "groups", threshold: float = DEFAULT_THRESHOLD,
                      joint_names: Sequence[str] | None = None, missing: Missing = "zero") -> np.ndarray:
    """Dense reference: belief maps -> semantic channels (module docstring).

    Args:
        belief_maps: ``(V, J, H, W)`` in [0, 1].
        mode: one of :data:`MODES`.
        threshold: the belief below which a pixel is unlabelled (``label``) or a joint is
            missing (``abstain``).
        joint_names: the ``J`` joint names; needed for ``groups`` / ``limbs``.
        missing: ``"zero"`` or ``"abstain"`` (a view missing a joint sets that channel to 1).

    Returns:
        ``(V, C, H, W)`` float32 in [0, 1] (:func:`num_channels`).

    Raises:
        ConfigError: an unknown mode or missing rule, a rule the mode does not take, or the
            joint names missing for a grouping.
    """
    _check_mode(mode, missing)
    V, J, H, W = belief_maps.shape
    if mode in GROUPINGS and (joint_names is None or len(joint_names) != J):
        raise ConfigError(f"{mode} mode needs the {J} joint names")
    if mode in ("per_joint", *GROUPINGS):
        if mode == "per_joint":
            out = belief_maps.astype(np.float32, copy=True)
        else:
            groups = joint_groups(joint_names, mode)
            out = np.zeros((V, len(GROUPINGS[mode]), H, W), np.float32)
            for g in range(len(GROUPINGS[mode])):
                if (groups == g).any():
                    out[:, g] = belief_maps[:, groups == g].max(axis=1)
        if missing == "abstain":
            out = _abstain(out, belief_maps.max(axis=(2, 3)), mode, threshold, joint_names or ())
        return out
    label, conf = label_image(belief_maps)
    value = conf if mode == "confidence" else _label_channel(label, conf, J, threshold)
    return value[:, None].astype(np.float32)


def semantic_channels_from_detections(detections: Detections2D, width: int, height: int, mode: Mode = "groups",
                                      sigma: float | np.ndarray | None = None,
                                      threshold: float = DEFAULT_THRESHOLD, missing: Missing = "zero") -> np.ndarray:
    """Fast path: equal to ``semantic_channels(belief_maps(detections, width, height, sigma),
    mode, threshold, detections.joint_names, missing)``, drawn window by window.

    Args:
        detections: one frame's detections (``V`` views, ``J`` joints).
        width: image width, px.
        height: image height, px.
        mode: one of :data:`MODES`.
        sigma: belief width, px, scalar or ``(V, J)``; None: the detections' own.
        threshold: as in :func:`semantic_channels`.
        missing: ``"zero"`` or ``"abstain"``.

    Returns:
        ``(V, C, H, W)`` float32 in [0, 1].

    Raises:
        ConfigError: an unknown mode or missing rule, or no sigma given and none carried.
    """
    _check_mode(mode, missing)
    V, J = detections.confidence.shape
    if mode in ("per_joint", *GROUPINGS):
        if mode == "per_joint":
            out = belief_maps(detections, width, height, sigma)
        else:
            out = _group_maxima(detections, width, height, sigma, mode)
        if missing == "abstain":
            out = _abstain(out, _peak_maxima(detections, width, height, sigma), mode, threshold, detections.joint_names)
        return out
    conf = np.zeros((V, height, width), np.float32)
    label = np.zeros((V, height, width), np.int64)
    # Per joint in index order, the running max/argmax of the dense reference: a later joint
    # wins only where strictly greater (np.argmax keeps the first maximum).
    windows = sorted(gaussian_windows(detections, width, height, sigma), key=lambda w: (w[0], w[1]))
    for v, j, rows, cols, patch, amp in windows:
        value = np.multiply(patch, amp, out=patch)
        c, lab = conf[v, rows, cols], label[v, rows, cols]
        better = value > c
        c[better] = value[better]
        lab[better] = j
    if mode == "confidence":
        return conf[:, None]
    return _label_channel(label, conf, J, threshold)[:, None]


def _group_maxima(detections: Detections2D, width: int, height: int, sigma: float | np.ndarray | None,
                  grouping: str, out: np.ndarray | None = None, drawn: list | None = None) -> np.ndarray:
    """``(V, G, H, W)``: per group the max over its joints' peaks, drawn window by window into
    ``out`` (zeros; a new array if None); ``drawn`` collects the ``(view, group, rows, cols)``
    windows."""
    groups = joint_groups(detections.joint_names, grouping)
    if out is None:
        out = np.zeros((detections.num_views, len(GROUPINGS[grouping]), height, width), np.float32)
    for v, j, rows, cols, patch, amp in gaussian_windows(detections, width, height, sigma):
        target = out[v, groups[j], rows, cols]
        np.maximum(target, np.multiply(patch, amp, out=patch), out=target)
        if drawn is not None:
            drawn.append((v, groups[j], rows, cols))
    return out


class GroupChannelCanvas:
    """The ``groups`` / ``limbs`` channels of frame after frame drawn into one recycled
    ``(V, G, H, W)`` float32 array (at 8 x 480 x 270, 20 MB that would otherwise be
    allocated and zero-filled every frame): :meth:`draw` clears only the windows the
    previous frame drew and the planes it filled with 1 (abstaining views), so its result
    equals :func:`semantic_channels_from_detections` with the same ``missing`` rule. The
    array it returns is overwritten by the next call.

    Args:
        views: ``V``.
        width: image width, px.
        height: image height, px.
        mode: ``"groups"`` or ``"limbs"``.

    Raises:
        ConfigError: another mode.
    """

    def __init__(self, views: int, width: int, height: int, mode: Mode = "groups"):
        if mode not in GROUPINGS:
            raise ConfigError(f"GroupChannelCanvas draws the {sorted(GROUPINGS)} modes, not {mode!r}")
        self.width, self.height, self.mode = width, height, mode
        self.channels = np.zeros((views, len(GROUPINGS[mode]), height, width), np.float32)
        self._drawn: list = []
        self._filled = np.zeros(self.channels.shape[:2], bool)

    def draw(self, detections: Detections2D, sigma: float | np.ndarray | None = None, missing: Missing = "zero",
             threshold: float = DEFAULT_THRESHOLD) -> np.ndarray:
        """This frame's channels, equal to :func:`semantic_channels_from_detections` with the same
        ``missing`` rule, drawn into the recycled array (overwritten by the next call).

        Args:
            detections: one frame's detections, as many views as the canvas.
            sigma: belief width, px, scalar or ``(V, J)``; None: the detections' own.
            missing: ``"zero"`` or ``"abstain"``.
            threshold: the peak below which a joint is missing (``abstain``).

        Returns:
            ``(V, G, H, W)`` float32, the canvas itself.

        Raises:
            ConfigError: a bad missing rule or a different view count.
        """
        check_missing(self.mode, missing, "GroupChannelCanvas")
        if detections.num_views != self.channels.shape[0]:
            raise ConfigError(f"GroupChannelCanvas has {self.channels.shape[0]} views, detections have {detections.num_views}")
        for v, g, rows, cols in self._drawn:
            self.channels[v, g, rows, cols] = 0.0
        self.channels[self._filled] = 0.0
        self._drawn = []
        out = _group_maxima(detections, self.width, self.height, sigma, self.mode, self.channels, self._drawn)
        self._filled[:] = False
        if missing == "abstain":
            self._filled = _missing_channels(_peak_maxima(detections, self.width, self.height, sigma), self.mode,
                                             threshold, detections.joint_names)
            out[self._filled] = 1.0
        return out


def _peak_maxima(detections: Detections2D, width: int, height: int, sigma: float | np.ndarray | None) -> np.ndarray:
    """``(V, J)`` the maximum of each joint's belief map in each view (0 where it has no peak)."""
    out = np.zeros(detections.confidence.shape, np.float32)
    for v, j, _, _, patch, amp in gaussian_windows(detections, width, height, sigma):
        out[v, j] = max(out[v, j], float((amp * patch).max()))
    return out
