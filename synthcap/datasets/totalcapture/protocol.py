"""The TotalCapture evaluation protocol of the paper (Sec. 4.2; Trumble et al. BMVC 2017).

Splits (subjects ``S1`` .. ``S5``, sequences as TotalCapture names them):

- ``train``: subjects S1-S3, sequences rom1-3, walking1, walking3, freestyle1, freestyle2,
  acting1, acting2.
- ``test``: walking2, freestyle3, acting3 on S1-S5; S1-S3 are the *seen* subjects, S4 and
  S5 the *unseen* ones (none of their sequences is in training).

Evaluation joints: ``tc17`` (the paper's 17) or ``tc16`` (later work);
:mod:`synthcap.motion.joint_sets`. Cameras: 1-based TotalCapture camera numbers, all 8
(``()``) or a subset such as 1, 3, 5, 7 (the paper's 4-camera experiments). Frame
subsampling: every ``frame_step``-th frame (1 = all, 60 Hz).

A dataset on disk may hold only part of the dataset: :func:`split_sequences` lists the
(subject, sequence) pairs of a split that a discovered dataset has, and
:func:`missing_sequences` those it lacks (for the report).
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np

from synthcap.datasets.totalcapture.layout import discover
from synthcap.datasets.totalcapture.options import TotalCaptureOptions
from synthcap.errors import ConfigError, InputFormatError
from synthcap.motion.joint_sets import JOINT_SETS

SUBJECTS = ("S1", "S2", "S3", "S4", "S5")
SEEN_SUBJECTS = ("S1", "S2", "S3")
UNSEEN_SUBJECTS = ("S4", "S5")
TRAIN_SEQUENCES = ("rom1", "rom2", "rom3", "walking1", "walking3", "freestyle1", "freestyle2", "acting1", "acting2")
TEST_SEQUENCES = ("walking2", "freestyle3", "acting3")
NUM_CAMERAS = 8
CAMERA_SUBSETS = {"all": (), "odd": (1, 3, 5, 7)}  # () = every camera
EVAL_JOINT_SETS = ("tc17", "tc16")

Pair = tuple[str, str]  # (subject "S1", sequence "walking2")


def normalise_subject(subject: str) -> str:
    """A TotalCapture subject's canonical name: ``"s1"`` / ``"S1"`` -> ``"S1"``.

    Args:
        subject: ``S<n>`` in any case.

    Returns:
        One of :data:`SUBJECTS`.

    Raises:
        ConfigError: anything that is not S1 .. S5.
    """
    match = re.fullmatch(r"[sS]([1-9]\d*)", subject.strip())
    if not match or f"S{match.group(1)}" not in SUBJECTS:
        raise ConfigError(f"TotalCapture subject: expected one of {', '.join(SUBJECTS)}, got {subject!r}")
    return f"S{match.group(1)}"


@dataclass(frozen=True)
class Split:
    """A set of (subject, sequence) pairs: every sequence of ``sequences`` on every subject."""

    name: str
    subjects: tuple[str, ...]
    sequences: tuple[str, ...]

    def __post_init__(self) -> None:
        if not self.subjects or not self.sequences:
            raise ConfigError(f"split {self.name!r}: needs subjects and sequences")
        object.__setattr__(self, "subjects", tuple(normalise_subject(s) for s in self.subjects))
        object.__setattr__(self, "sequences", tuple(s.lower() for s in self.sequences))

    def pairs(self) -> list[Pair]:
        """Every (subject, sequence) of the split, subject-major."""
        return [(s, q) for s in self.subjects for q in self.sequences]

    def __contains__(self, pair: Pair) -> bool:
        subject, sequence = pair
        return normalise_subject(subject) in self.subjects and sequence.lower() in self.sequences

    def restricted(self, subjects: Sequence[str]) -> "Split":
        """The split on some of its subjects only.

        Args:
            subjects: subjects of the split (any case).

        Returns:
            The restricted split.

        Raises:
            ConfigError: a subject is malformed or not in the split.
        """
        chosen = tuple(normalise_subject(s) for s in subjects)
        outside = [s for s in chosen if s not in self.subjects]
        if outside:
            raise ConfigError(f"split {self.name!r} has subjects {', '.join(self.subjects)}, not {', '.join(outside)}")
        return dataclasses.replace(self, subjects=chosen)


TRAIN = Split("train", SEEN_SUBJECTS, TRAIN_SEQUENCES)
TEST = Split("test", SUBJECTS, TEST_SEQUENCES)
SPLITS = {"train": TRAIN, "test": TEST}


def get_split(name: str) -> Split:
    """A split of the protocol by name.

    Args:
        name: ``"train"`` or ``"test"``.

    Returns:
        :data:`TRAIN` or :data:`TEST`.

    Raises:
        ConfigError: an unknown name.
    """
    if name not in SPLITS:
        raise ConfigError(f"unknown TotalCapture split {name!r}; choose from {', '.join(SPLITS)}")
    return SPLITS[name]


def subject_split(subject: str) -> str:
    """Whether the paper's networks saw a subject in training.

    Args:
        subject: ``S1`` .. ``S5`` (any case).

    Returns:
        ``"seen"`` for S1-S3 (in the training split), ``"unseen"`` for S4-S5.

    Raises:
        ConfigError: not S1 .. S5.
    """
    return "unseen" if normalise_subject(subject) in UNSEEN_SUBJECTS else "seen"


def _available(pairs: Iterable[Pair]) -> dict[Pair, Pair]:
    """Canonical ``("S1", "walking2")`` -> the pair as given; subjects outside S1-S5 are ignored."""
    out = {}
    for subject, sequence in pairs:
        match = re.fullmatch(r"[sS]([1-9]\d*)", subject.strip())
        if match:
            out[(f"S{match.group(1)}", sequence.lower())] = (subject, sequence)
    return out


def split_sequences(split: Split | str, available: Iterable[Pair]) -> list[Pair]:
    """The pairs of a split that a dataset on disk has.

    Args:
        split: a :class:`Split` or its name.
        available: the dataset's ``(subject, sequence)`` pairs, e.g. ``discover(root).sequences``.

    Returns:
        The split's pairs found in ``available``, in the split's order, spelled as
        ``available`` spells them.

    Raises:
        ConfigError: an unknown split name.
    """
    split = get_split(split) if isinstance(split, str) else split
    have = _available(available)
    return [have[p] for p in split.pairs() if p in have]


def missing_sequences(split: Split | str, available: Iterable[Pair]) -> list[Pair]:
    """The pairs of a split that a dataset on disk lacks.

    Args:
        split: a :class:`Split` or its name.
        available: the dataset's ``(subject, sequence)`` pairs.

    Returns:
        The absent pairs, canonical (``("S4", "acting3")``), in the split's order.

    Raises:
        ConfigError: an unknown split name.
    """
    split = get_split(split) if isinstance(split, str) else split
    have = _available(available)
    return [p for p in split.pairs() if p not in have]


def parse_cameras(text: str) -> tuple[int, ...]:
    """Camera numbers from a command-line value.

    Args:
        text: ``"all"`` / ``""`` (every camera), ``"odd"`` (1, 3, 5, 7) or comma-separated
            1-based numbers (``"1,3,5,7"``).

    Returns:
        The camera numbers; ``()`` for every camera.

    Raises:
        ConfigError: not numbers, or numbers that :func:`check_cameras` refuses.
    """
    text = text.strip().lower()
    if text in CAMERA_SUBSETS or not text:
        return CAMERA_SUBSETS.get(text, ())
    try:
        cameras = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise ConfigError(f"cameras: expected 'all', 'odd' or comma-separated camera numbers 1-{NUM_CAMERAS}, "
                          f"got {text!r}") from None
    return check_cameras(cameras)


def check_cameras(cameras: Sequence[int]) -> tuple[int, ...]:
    """Validate 1-based TotalCapture camera numbers.

    Args:
        cameras: camera numbers; empty means every camera.

    Returns:
        The numbers as a tuple of ints (``()`` unchanged).

    Raises:
        ConfigError: a number outside 1..8, a repeat, or a single camera (a hull needs two
            views).
    """
    cameras = tuple(int(c) for c in cameras)
    if not cameras:
        return ()
    bad = [c for c in cameras if not 1 <= c <= NUM_CAMERAS]
    if bad:
        raise ConfigError(f"cameras: TotalCapture has cameras 1-{NUM_CAMERAS}, got {bad}")
    if len(set(cameras)) != len(cameras):
        raise ConfigError(f"cameras: repeated camera in {list(cameras)}")
    if len(cameras) < 2:
        raise ConfigError(f"cameras: at least 2 are needed for a visual hull, got {list(cameras)}")
    return cameras


@dataclass(frozen=True)
class Protocol:
    """One evaluation / training protocol on TotalCapture.

    Attributes:
        split: ``train`` or ``test``.
        subjects: restrict the split to these (``()`` = all of it).
        joint_set: ``tc17`` (paper) or ``tc16``.
        cameras: 1-based camera numbers (``()`` = all 8).
        frame_step: use every ``frame_step``-th frame (>= 1; 1 = 60 Hz).

    Raises:
        ConfigError: on construction, for any value outside those.
    """

    split: str = "test"
    subjects: tuple[str, ...] = ()
    joint_set: str = "tc17"
    cameras: tuple[int, ...] = ()
    frame_step: int = 1

    def __post_init__(self) -> None:
        get_split(self.split)
        if self.joint_set not in EVAL_JOINT_SETS or self.joint_set not in JOINT_SETS:
            raise ConfigError(f"joint_set: expected one of {', '.join(EVAL_JOINT_SETS)}, got {self.joint_set!r}")
        object.__setattr__(self, "cameras", check_cameras(self.cameras))
        object.__setattr__(self, "subjects", tuple(normalise_subject(s) for s in self.subjects))
        if isinstance(self.frame_step, bool) or not isinstance(self.frame_step, int) or self.frame_step < 1:
            raise ConfigError(f"frame_step: expected an integer >= 1, got {self.frame_step!r}")
        self.selected_split()  # subjects must belong to the split

    def selected_split(self) -> Split:
        """The split, restricted to :attr:`subjects` when they are given."""
        split = get_split(self.split)
        return split.restricted(self.subjects) if self.subjects else split

    def sequences(self, available: Iterable[Pair]) -> list[Pair]:
        """The protocol's pairs that a dataset on disk has (:func:`split_sequences`).

        Args:
            available: the dataset's ``(subject, sequence)`` pairs.

        Returns:
            The pairs found, in the split's order, spelled as ``available`` spells them.
        """
        return split_sequences(self.selected_split(), available)

    def missing(self, available: Iterable[Pair]) -> list[Pair]:
        """The protocol's pairs that a dataset on disk lacks (:func:`missing_sequences`).

        Args:
            available: the dataset's ``(subject, sequence)`` pairs.

        Returns:
            The absent pairs, canonical.
        """
        return missing_sequences(self.selected_split(), available)

    def reader_options(self, base: TotalCaptureOptions | None = None) -> TotalCaptureOptions:
        """Reader options with this protocol's cameras and frame step.

        Args:
            base: the other options; None takes the reader's defaults.

        Returns:
            ``base`` with ``cameras`` and ``frame_step`` replaced.
        """
        return dataclasses.replace(base or TotalCaptureOptions(), cameras=self.cameras, frame_step=self.frame_step)


def sequence_detections(template: str, pair: Pair) -> str:
    """The 2D detections source of one sequence, from a template.

    Args:
        template: a path with ``{take}`` (``s1_walking2``), ``{subject}`` (``S1``) and
            ``{sequence}`` (``walking2``) placeholders (or none).
        pair: ``(subject, sequence)``.

    Returns:
        The filled-in path.

    Raises:
        ConfigError: another placeholder, or a subject that is not S1 .. S5.
    """
    subject, sequence = normalise_subject(pair[0]), pair[1].lower()
    try:
        return template.format(take=f"{subject.lower()}_{sequence}", subject=subject, sequence=sequence)
    except (KeyError, IndexError, ValueError):
        raise ConfigError(f"detections {template!r}: the only placeholders are {{take}}, {{subject}} and "
                          "{sequence}") from None


def import_split(root: str | Path, cache: str | Path, protocol: Protocol, options: TotalCaptureOptions | None = None,
                 log: Callable[[str], None] = print) -> list[Path]:
    """The take files of the protocol's sequences under ``root``, imported into ``cache``
    (reused when already there with the same options).

    2D detections (``options.detections``) belong to one sequence each, so with several
    sequences the source must name them by a placeholder (:func:`sequence_detections`, e.g.
    ``openpose/{take}`` or ``detections/{take}.npz``).

    Args:
        root: the dataset root.
        cache: the cache folder.
        protocol: which sequences, cameras and frame step.
        options: the other reader options (None: defaults).
        log: where the line naming the split's absent sequences goes.

    Returns:
        The take files, in the split's order.

    Raises:
        InputFormatError: the dataset has none of the split's sequences, or a file is
            malformed.
        ConfigError: one detections source for several sequences, or a bad placeholder.
    """
    # deferred: the cache loads torch, cv2 and h5py; the split tables here are read without them
    from synthcap.datasets.totalcapture.cache import import_totalcapture

    index = discover(root)
    pairs = protocol.sequences(index.sequences)
    if not pairs:
        found = ", ".join(f"{s}/{q}" for s, q in index.sequences) or "nothing"
        raise InputFormatError(f"none of the {protocol.split} split's sequences is here (found: {found})", root)
    missing = protocol.missing(index.sequences)
    if missing:
        log(f"not in the dataset ({len(missing)} of the {protocol.split} split): "
            + ", ".join(f"{s}/{q}" for s, q in missing))
    options = protocol.reader_options(options)
    if not options.detections:
        return import_totalcapture(root, cache, pairs, options)
    sources = [sequence_detections(options.detections, p) for p in pairs]
    if len(set(sources)) < len(sources):
        raise ConfigError(f"detections {options.detections!r} gives {len(pairs)} sequences the same 2D detections: "
                          "name the sequence in it, e.g. 'openpose/{take}' or 'detections/{take}.npz'")
    return [import_totalcapture(root, cache, [p], dataclasses.replace(options, detections=s))[0]
            for p, s in zip(pairs, sources)]


def select_fraction(count: int, fraction: float, seed: int = 0) -> np.ndarray:
    """Sorted indices of a deterministic random ``fraction`` of ``count`` items (at least one).

    The items are ranked by one seeded permutation and the first ``round(fraction * count)``
    kept, so for one seed a smaller fraction is a subset of a larger one (a Table 8 style
    study trains on nested subsets).

    Args:
        count: number of items (``>= 1``).
        fraction: share to keep, in (0, 1].
        seed: seed of the permutation.

    Returns:
        ``(K,)`` int64 indices, increasing.

    Raises:
        ConfigError: ``fraction`` outside (0, 1] or ``count < 1``.
    """
    if not 0.0 < fraction <= 1.0:
        raise ConfigError(f"fraction: expected 0 < fraction <= 1, got {fraction!r}")
    if count < 1:
        raise ConfigError("fraction: nothing to select from (no training items)")
    order = np.random.default_rng(seed).permutation(count)
    keep = max(1, int(round(fraction * count)))
    return np.sort(order[:keep])


__all__ = ["CAMERA_SUBSETS", "EVAL_JOINT_SETS", "NUM_CAMERAS", "Pair", "Protocol", "SEEN_SUBJECTS", "SPLITS",
           "SUBJECTS", "Split", "TEST", "TEST_SEQUENCES", "TRAIN", "TRAIN_SEQUENCES", "UNSEEN_SUBJECTS", "check_cameras",
           "get_split", "import_split", "missing_sequences", "normalise_subject", "parse_cameras", "select_fraction",
           "sequence_detections", "split_sequences", "subject_split"]
