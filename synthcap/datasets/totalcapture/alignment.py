"""Which frame of each TotalCapture stream makes take frame ``t``.

Video (RGB and matte videos share one timeline), Vicon and IMU of a sequence differ in
length by a few frames. By default all streams start together and the take is as long as
the shortest (the public tools' rule); an offset drops frames at the start of one stream.
Then every ``step``-th frame is kept, at most ``max_frames`` of them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from synthcap.errors import InputFormatError


@dataclass(frozen=True)
class Alignment:
    """Which frame of each stream makes each take frame.

    Attributes:
        lengths: frames per stream (and per file, e.g. ``"video cam3"``) as found.
        starts: first frame used of each stream (0-based).
        step: every ``step``-th frame is kept.
        num_frames: frames of the take.
    """

    lengths: Mapping[str, int]
    starts: Mapping[str, int]
    step: int
    num_frames: int

    def frame(self, stream: str, t: int) -> int:
        """The stream's frame of take frame ``t``.

        Args:
            stream: a key of :attr:`starts` (``"video"``, ``"vicon"``, ``"imu"``).
            t: 0-based take frame.

        Returns:
            The 0-based frame index in that stream.
        """
        return self.starts[stream] + t * self.step

    def rows(self, stream: str) -> slice:
        """The stream's frames of the whole take.

        Args:
            stream: a key of :attr:`starts`.

        Returns:
            A slice over the stream's frames (``num_frames`` of them).
        """
        start = self.starts[stream]
        return slice(start, start + (self.num_frames - 1) * self.step + 1, self.step)

    def to_dict(self) -> dict[str, Any]:
        """The alignment as JSON-ready values (for a take's attributes)."""
        return {"lengths": dict(self.lengths), "starts": dict(self.starts), "step": self.step, "num_frames": self.num_frames}


def align(lengths: Mapping[str, int], starts: Mapping[str, int], step: int = 1, max_frames: int = 0,
          where: str = "") -> Alignment:
    """Start-align the streams (after ``starts``), truncate to the shortest, subsample.

    Args:
        lengths: frames per stream; holds every stream of ``starts`` (and may hold per-file
            lengths, which are reported only).
        starts: per stream, the frames dropped at its start.
        step: keep every ``step``-th frame (``>= 1``).
        max_frames: at most this many frames (0: no limit).
        where: the sequence, for the message.

    Returns:
        The alignment.

    Raises:
        InputFormatError: no frame is left in some stream (the message names ``where``).
    """
    usable = {s: lengths[s] - starts[s] for s in starts}
    shortest = min(usable.values())
    if shortest < 1:
        detail = ", ".join(f"{s} {lengths[s]} frames from {starts[s]}" for s in starts)
        raise InputFormatError(f"{where}: no frames left to align ({detail})")
    count = (shortest - 1) // step + 1
    if max_frames:
        count = min(count, max_frames)
    return Alignment(dict(lengths), dict(starts), step, count)
