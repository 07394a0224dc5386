"""TotalCapture's per-camera mp4 videos, read with OpenCV one frame at a time.

:class:`VideoStream` yields the frames of a chosen range (``start``, ``step``, ``count``),
decoding only the frames it returns (the others are grabbed, not converted) and never
holding more than one frame. Frames come out as RGB ``(H, W, 3)`` uint8 (OpenCV decodes
BGR), resized to the requested size with area averaging when smaller. Matte videos are
grey in all three channels: read them ``grey`` and :func:`matte_image` gives ``(H, W)``
float32 in [0, 1].

The clean plate of a camera (:func:`estimate_clean_plate`) is the per-pixel median of
``samples`` frames spread evenly over the take's range (seeking between them), so even a
60 s take costs ``samples`` decodes per camera, not a pass over the video.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from synthcap.errors import InputFormatError
from synthcap.vision.matting import median_clean_plate

# Frames closer than this are reached by grabbing forward rather than by seeking.
SEEK_GAP = 48


class VideoStream:
    """One mp4 file read with OpenCV, one frame at a time.

    Args:
        path: the video.
        size: ``(width, height)`` (px) of the frames it returns; None keeps the native size.

    Attributes:
        native_size: ``(width, height)`` of the file (px). num_frames: frames its header
        promises. fps: its frame rate (Hz). size: ``(width, height)`` of returned frames.

    Raises:
        InputFormatError: OpenCV cannot open the file, or it has no frames.
    """

    def __init__(self, path: str | Path, size: tuple[int, int] | None = None):
        self.path = Path(path)
        self._cap = cv2.VideoCapture(str(self.path))
        if not self._cap.isOpened():
            raise InputFormatError("OpenCV cannot open this video (missing, empty or not a video)", self.path)
        self.native_size = (int(self._cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(self._cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
        self.num_frames = int(self._cap.get(cv2.CAP_PROP_FRAME_COUNT))
        self.fps = float(self._cap.get(cv2.CAP_PROP_FPS))
        if self.native_size[0] < 1 or self.num_frames < 1:
            self.close()
            raise InputFormatError(f"video has no frames (size {self.native_size}, {self.num_frames} frames)", self.path)
        self.size = size or self.native_size
        self._next = 0  # index of the frame the next grab returns

    def close(self) -> None:
        """Release the file (also done on leaving a ``with`` block)."""
        self._cap.release()

    def __enter__(self) -> "VideoStream":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _goto(self, index: int) -> None:
        if index < self._next or index - self._next > SEEK_GAP:
            self._cap.set(cv2.CAP_PROP_POS_FRAMES, index)
            self._next = index
        while self._next < index:
            if not self._cap.grab():
                raise self._ended(index)
            self._next += 1

    def _ended(self, index: int) -> InputFormatError:
        return InputFormatError(
            f"video ends before frame {index} although its header promises {self.num_frames} frames "
            "(a truncated file? set an offset or max_frames to stay inside it)", self.path)

    def read(self, index: int, grey: bool = False) -> np.ndarray:
        """One frame of the video.

        Args:
            index: 0-based frame.
            grey: return grey ``(H, W)`` (for matte videos; converted before resizing, which is
                3x cheaper) instead of RGB.

        Returns:
            ``(H, W, 3)`` uint8 RGB, or ``(H, W)`` uint8 grey, at :attr:`size`.

        Raises:
            InputFormatError: the video ends before ``index``.
        """
        self._goto(index)
        ok, frame = self._cap.read()
        if not ok:
            raise self._ended(index)
        self._next = index + 1
        frame = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY if grey else cv2.COLOR_BGR2RGB)
        if (frame.shape[1], frame.shape[0]) != self.size:
            shrink = self.size[0] < frame.shape[1]
            frame = cv2.resize(frame, self.size, interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)
        return frame

    def frames(self, start: int, count: int, step: int = 1) -> Iterator[np.ndarray]:
        """Frames ``start, start + step, ...`` in order, RGB (see :meth:`read`).

        Args:
            start: first 0-based frame.
            count: number of frames.
            step: frames between two returned ones.

        Yields:
            ``(H, W, 3)`` uint8 RGB frames at :attr:`size`.

        Raises:
            InputFormatError: the video ends early.
        """
        for k in range(count):
            yield self.read(start + k * step)


def matte_image(frame_grey: np.ndarray) -> np.ndarray:
    """A matte-video frame read ``grey`` as a soft matte.

    Args:
        frame_grey: ``(..., H, W)`` uint8.

    Returns:
        ``(..., H, W)`` float32 in [0, 1] (value / 255).
    """
    return frame_grey.astype(np.float32) * np.float32(1.0 / 255.0)


def sample_indices(start: int, count: int, step: int, samples: int) -> list[int]:
    """Frame indices spread evenly over a range.

    Args:
        start: first frame of the range (0-based).
        count: frames in the range.
        step: frames between two frames of the range.
        samples: how many to pick (fewer if ``count`` is smaller).

    Returns:
        Up to ``samples`` distinct indices of ``start + step * (0 .. count - 1)``, increasing.
    """
    picks = np.unique(np.linspace(0, count - 1, min(samples, count)).round().astype(int))
    return [start + step * int(k) for k in picks]


def estimate_clean_plate(path: str | Path, size: tuple[int, int] | None, start: int, count: int, step: int = 1,
                         samples: int = 32) -> np.ndarray:
    """The per-pixel median of ``samples`` frames spread over a range of a video.

    Args:
        path: the camera's RGB video.
        size: ``(width, height)`` (px) of the plate; None keeps the native size.
        start: first frame of the range (0-based).
        count: frames in the range.
        step: frames between two frames of the range.
        samples: frames to take the median of.

    Returns:
        ``(H, W, 3)`` uint8 RGB.

    Raises:
        InputFormatError: the video cannot be opened or ends early.
    """
    with VideoStream(path, size) as video:
        frames = (video.read(i) for i in sample_indices(start, count, step, samples))
        return median_clean_plate(frames, max_samples=max(samples, 1))
