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
    """``lengths``: frames per stream (and per file, e.g. ``"video cam3"``) as found;
    ``starts``: first frame used of each stream; every ``step``-th frame; ``num_frames``."""

    lengths: Mapping[str, int]
    starts: Mapping[str, int]
    step: int
    num_frames: int

    def frame(self, stream: str, t: int) -> int:
        """The stream's frame index of take frame ``t``."""
        return self.starts[stream] + t * self.step

    def rows(self, stream: str) -> slice:
        """The stream's frames of the whole take, as a slice."""
        start = self.starts[stream]
        return slice(start, start + (self.num_frames - 1) * self.step + 1, self.step)

    def to_dict(self) -> dict[str, Any]:
        return {"lengths": dict(self.lengths), "starts": dict(self.starts), "step": self.step, "num_frames": self.num_frames}


def align(lengths: Mapping[str, int], starts: Mapping[str, int], step: int = 1, max_frames: int = 0,
          where: str = "") -> Alignment:
    """Start-aligned (after ``starts``), truncated to the shortest stream, subsampled.

    ``lengths`` holds every stream of ``starts`` (and may hold per-file lengths, which are
    reported only). Raises InputFormatError naming ``where`` when nothing is left.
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
