"""A contact sheet of one rendered frame: per view the matte, the colour-mapped part labels
and the RGB side by side, with the view names and a legend of the part colours."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import cv2
import numpy as np

# One colour per part label (1-based); left parts warm, right parts cool, axial neutral-ish.
_TAB20 = np.array(
    [
        [31, 119, 180], [174, 199, 232], [255, 127, 14], [255, 187, 120], [44, 160, 44], [152, 223, 138],
        [214, 39, 40], [255, 152, 150], [148, 103, 189], [197, 176, 213], [140, 86, 75], [196, 156, 148],
        [227, 119, 194], [247, 182, 210], [127, 127, 127], [199, 199, 199], [188, 189, 34], [219, 219, 141],
        [23, 190, 207], [158, 218, 229],
    ],
    dtype=np.uint8,
)  # fmt: skip
FONT = cv2.FONT_HERSHEY_SIMPLEX
GAP = 4  # pixels between panels


def label_palette(count: int) -> np.ndarray:
    """The colours of part labels.

    Args:
        count: number of labels (``>= 0``).

    Returns:
        ``(count + 1, 3)`` uint8 RGB: row 0 (background) black, row ``k`` label ``k``'s colour.
    """
    colours = np.vstack([np.zeros((1, 3), np.uint8), _TAB20[np.arange(count) % len(_TAB20)]])
    return colours


def colourise_labels(labels: np.ndarray, count: int) -> np.ndarray:
    """Colour part-label images through :func:`label_palette`.

    Args:
        labels: ``(..., H, W)`` integer part labels (0 background).
        count: number of labels (the palette grows to the largest label present).

    Returns:
        ``(..., H, W, 3)`` uint8 RGB.
    """
    palette = label_palette(max(count, int(labels.max(initial=0))))
    return palette[labels]


def _caption(image: np.ndarray, text: str) -> None:
    scale = max(image.shape[0] / 540.0, 0.4)
    thickness = max(int(round(scale * 2)), 1)
    org = (6, int(22 * scale) + 4)
    cv2.putText(image, text, org, FONT, scale, (0, 0, 0), thickness + 2, cv2.LINE_AA)
    cv2.putText(image, text, org, FONT, scale, (255, 255, 255), thickness, cv2.LINE_AA)


def _legend(names: Sequence[str], width: int) -> np.ndarray:
    palette = label_palette(len(names))
    cell_w, cell_h = 180, 28
    per_row = max(width // cell_w, 1)
    rows = (len(names) + per_row - 1) // per_row
    legend = np.full((rows * cell_h + 8, width, 3), 255, np.uint8)
    for k, name in enumerate(names):
        x, y = (k % per_row) * cell_w + 6, (k // per_row) * cell_h + 6
        cv2.rectangle(legend, (x, y), (x + 18, y + 18), tuple(int(c) for c in palette[k + 1]), -1)
        cv2.putText(legend, f"{k + 1} {name}", (x + 24, y + 15), FONT, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    return legend


def contact_sheet(
    frame: dict[str, np.ndarray],
    camera_names: Sequence[str],
    segment_names: Sequence[str],
    views_per_row: int = 2,
    title: str = "",
) -> np.ndarray:
    """Compose the contact sheet of one rendered frame.

    Each view is a block ``matte | labels | RGB`` captioned with its camera name and
    foreground pixel count (``NOT VISIBLE`` when the person is out of view); a legend of the
    part colours goes below.

    Args:
        frame: a :meth:`MultiViewRenderer.render` output with ``matte`` ``(V, H, W)`` float in
            [0, 1], ``labels`` ``(V, H, W)`` uint8, ``rgb`` ``(V, H, W, 3)`` uint8 and optionally
            ``foreground_pixels`` ``(V,)``.
        camera_names: ``V`` names, for the captions.
        segment_names: the part labels' names, for the legend.
        views_per_row: view blocks per row of the sheet.
        title: a line above the sheet ("" for none).

    Returns:
        The sheet, ``(H', W', 3)`` uint8 RGB.
    """
    matte, labels, rgb = frame["matte"], frame["labels"], frame["rgb"]
    V, H, W = matte.shape
    coloured = colourise_labels(labels, len(segment_names))
    blocks = []
    for v in range(V):
        panels = [np.repeat((np.clip(matte[v], 0, 1) * 255 + 0.5).astype(np.uint8)[..., None], 3, axis=2),
                  coloured[v].copy(), rgb[v].copy()]  # fmt: skip
        count = int(frame["foreground_pixels"][v]) if "foreground_pixels" in frame else int((matte[v] > 0).sum())
        seen = f"{count} px" if count else "NOT VISIBLE"
        for panel, what in zip(panels, ("matte", "labels", "rgb")):
            _caption(panel, f"{camera_names[v]} {what}" + (f" ({seen})" if what == "matte" else ""))
        sep = np.full((H, GAP, 3), 255, np.uint8)
        blocks.append(np.concatenate([panels[0], sep, panels[1], sep, panels[2]], axis=1))
    blank = np.zeros_like(blocks[0])
    rows = []
    for r in range(0, V, views_per_row):
        row = blocks[r : r + views_per_row] + [blank] * (views_per_row - len(blocks[r : r + views_per_row]))
        sep = np.full((H, 3 * GAP, 3), 255, np.uint8)
        rows.append(np.concatenate([x for b in row for x in (b, sep)][:-1], axis=1))
    width = rows[0].shape[1]
    hsep = np.full((GAP, width, 3), 255, np.uint8)
    parts = [x for row in rows for x in (row, hsep)]
    if title:
        head = np.full((36, width, 3), 255, np.uint8)
        cv2.putText(head, title, (8, 26), FONT, 0.8, (0, 0, 0), 2, cv2.LINE_AA)
        parts.insert(0, head)
    parts.append(_legend(segment_names, width))
    return np.concatenate(parts, axis=0)


def write_contact_sheet(path: str | Path, sheet: np.ndarray) -> Path:
    """Write an RGB sheet as PNG (parent folders made).

    Args:
        path: the PNG file.
        sheet: ``(H, W, 3)`` uint8 RGB.

    Returns:
        ``path``.

    Raises:
        OSError: OpenCV could not write the file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), np.ascontiguousarray(sheet[..., ::-1])):
        raise OSError(f"{path}: could not write the contact sheet PNG")
    return path
