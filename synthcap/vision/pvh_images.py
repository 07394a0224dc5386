"""The PVH's input images of one frame: channel groups read in place, checked once, and
the occupancy of their pixel cells, shared by every hull that reads them.

A frame's channels often come from different producers (the matte ``(V, H, W)``, the
semantic channels ``(V, 5, H, W)``); :class:`HullImages` keeps them as they are (no
concatenation: at 8 views of 480 x 270 a copy of 6 channels is 25 MB per frame) and
addresses channel ``c`` as a ``(V, 1, H, W)`` view.

Per frame and channel it computes, once, which cells of ``PIXEL_CELL x PIXEL_CELL`` pixels of
each view hold a non-zero pixel (the hulls' culling tests, :mod:`synthcap.vision.pvh_lattice`)
as an integral image, and it checks that every pixel is a finite non-negative number
(probabilities), both in one pass over the pixels. The pixels' IEEE-754 bit patterns read as
*unsigned* integers keep the values' order for finite values >= +0.0, above which lie +inf
and NaN and, above those, every negative number (sign bit set): their maxima over bands of
``PIXEL_CELL`` rows give the planes' maxima (at or above the pattern of +inf: a bad pixel)
and, once checked, the cells' maxima (0: an empty cell) from the 8x smaller bands. (Devices
other than the CPU take torch's signed maxima and minima instead: two passes.) A channel
that fails the check gets the exact check on the values (which accepts ``-0.0``, as ``>= 0``
does, and then takes the cell maxima of the values themselves) or its error.

**Bytes** (uint8 groups, the take files' quantisation: byte ``b`` is the value
``float32(b) * BYTE_SCALE``, ``float32(1/255)`` as
:data:`~synthcap.data.hdf5_take.MATTE_SCALE`, the same number as the files' float32 reading
gives) need no check (every byte is a value in [0, 1]), so their cell summary is made when
and where a hull first asks for it (:meth:`HullImages.integral_rows`: a hull that moves with the
performer reads the pixels its grid can reach, under half of each view at 8 views of a 2 m
cube; a group's summary grows when a hull asks for more), one 64-bit word per 8 bytes of a
cell row, and planes of ones are found by a sparse look, the planes passing it read whole.
The hulls sample float values: :meth:`HullImages.sampled`
converts, into a float32 scratch plane per view (:class:`FloatScratch`, shared by the channels
and kept frame after frame, so it stays in the caches), only the pixel boxes a hull asks for
(those of the cells it samples; a box held since the plane last held another channel is not
converted again), so a hull's numbers are those of the float32 images, bit for bit, without
converting the whole frame.
"""

from __future__ import annotations

import weakref
from typing import Sequence

import numpy as np
import torch

from synthcap.errors import InputFormatError

# Pixels per side of the cells whose occupancy the culling tests read.
PIXEL_CELL = 8
# The integer type of a float's bit pattern and the pattern of +inf: for finite values >= +0.0
# the patterns are the non-negative integers below it, ordered as the values.
# (The patterns of 1.0 find the planes that are 1 everywhere.)
# Bytes are their own patterns, all valid (no pattern reaches 256), 255 the value 1.
_BITS = {torch.float32: (torch.int32, 0x7F800000, 0x3F800000),
         torch.float64: (torch.int64, 0x7FF0000000000000, 0x3FF0000000000000),
         torch.uint8: (torch.uint8, 0x100, 0xFF)}
_UNSIGNED = {torch.int32: np.uint32, torch.int64: np.uint64}
# The float value of a byte: float32(byte) * BYTE_SCALE, the take files' float32 reading
# (synthcap.data.hdf5_take.MATTE_SCALE; data reads vision, so the constant is restated here).
BYTE_SCALE = np.float32(1.0 / 255.0)


class FloatScratch:
    """A float32 plane per view, ``(V, 1, H, W)``, into which :class:`HullImages` of bytes convert
    the pixels the hulls sample (:meth:`HullImages.sampled`); made of zeros, reused frame after
    frame (one hull's frames: the images that last converted there hold it, others that come
    back to it convert afresh)."""

    def __init__(self):
        self.planes: torch.Tensor | None = None
        self.host: np.ndarray | None = None  # the planes as a numpy array (CPU planes)
        self._holder = None  # weak reference to the HullImages whose pixels the planes hold
        self.held: dict[int, tuple[int, list]] = {}  # view -> (channel, pixel-cell boxes converted)

    def claim(self, images: "HullImages") -> torch.Tensor:
        """The planes for ``images`` (made or grown as zeros), forgetting what another's left."""
        V, (W, H) = images.num_views, images.size
        if self.planes is None or self.planes.shape != (V, 1, H, W) or self.planes.device != images.device:
            self.planes, self._holder = torch.zeros((V, 1, H, W), dtype=torch.float32, device=images.device), None
            self.host = self.planes.numpy() if self.planes.device.type == "cpu" else None
        if self._holder is None or self._holder() is not images:
            self._holder, self.held = weakref.ref(images), {}
        return self.planes


class HullImages:
    """The images of one frame: ``groups`` of ``(V, C_k, H, W)`` (or ``(V, H, W)``: one
    channel) float32 / float64 tensors or arrays, or uint8 bytes (value = byte / 255, see the
    module docstring), one device and dtype, channels in order.

    Args:
        groups: the channel groups (mattes, semantic channels), values in [0, 1].
        check: check the pixels and summarise the pixel cells now (else when first needed).
        scratch: for bytes, the :class:`FloatScratch` to convert them in (one reused frame
            after frame); None: one of their own.

    Raises:
        InputFormatError: no groups, groups of another shape, dtype or device than the first,
            or a pixel that is negative, infinite or NaN (the message names the channel).
    """

    def __init__(self, groups: Sequence[torch.Tensor | np.ndarray], check: bool = True,
                 scratch: FloatScratch | None = None):
        tensors = [torch.as_tensor(g) for g in groups]
        tensors = [t[:, None] if t.dim() == 3 else t for t in tensors]
        if not tensors:
            raise InputFormatError("PVH images: no channels given")
        first = tensors[0]
        for t in tensors:
            if t.dim() != 4 or t.shape[0] != first.shape[0] or t.shape[2:] != first.shape[2:]:
                raise InputFormatError(f"PVH images: channel groups must be (V, C, H, W) of one V, H, W; got shapes "
                                       f"{[tuple(x.shape) for x in tensors]}")
            if t.dtype not in _BITS or t.dtype != first.dtype or t.device != first.device:
                raise InputFormatError(f"PVH images: expected every channel group float32, every one float64 or every "
                                       f"one uint8 (bytes = 255 x value, as take files store them), on one device; got "
                                       f"{[(str(x.dtype), str(x.device)) for x in tensors]}")
        self.groups = [t if t.is_contiguous() else t.contiguous() for t in tensors]
        self._where = [(g, k) for g, t in enumerate(self.groups) for k in range(t.shape[1])]
        starts = np.cumsum([0] + [t.shape[1] for t in self.groups]).tolist()
        self._group_channels = [range(a, b) for a, b in zip(starts[:-1], starts[1:])]
        # Bytes: converted in ``scratch`` when sampled; a selection samples its parent's (and
        # reads its parent's cell summary).
        self._scratch = scratch
        self._parent: tuple[HullImages, list[int]] | None = None
        # Per group: cell occupancy (V, C_g, hc, wc), the region it covers (None: every cell)
        # and the planes that are 1 everywhere (V, C_g); the integral rows, a group's columns
        # filled once its occupancy is (re)computed.
        G = len(self.groups)
        self._occupancy: list[torch.Tensor | None] = [None] * G
        self._covered: list[np.ndarray | None] = [None] * G
        self._ones: list[torch.Tensor | None] = [None] * G
        self._integral: torch.Tensor | None = None
        self._filled = [False] * G
        self._arrays: list[np.ndarray | None] = [None] * G  # the groups as numpy arrays (CPU), when read so
        if check and not self.quantised:  # bytes need no check: summarised where first asked
            self._summarise()

    @classmethod
    def of(cls, images: "HullImages | torch.Tensor | np.ndarray") -> "HullImages":
        """``images`` as HullImages (a ``(V, C, H, W)`` array is one group)."""
        return images if isinstance(images, HullImages) else cls([images])

    # ------------------------------------------------------------------ shape
    @property
    def num_views(self) -> int:
        """The number ``V`` of views."""
        return self.groups[0].shape[0]

    @property
    def num_channels(self) -> int:
        """The number of channels over all groups."""
        return len(self._where)

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)`` in pixels."""
        return self.groups[0].shape[3], self.groups[0].shape[2]

    @property
    def dtype(self) -> torch.dtype:
        """The dtype of the images' values (one for all groups): float32 for bytes."""
        return torch.float32 if self.quantised else self.groups[0].dtype

    @property
    def quantised(self) -> bool:
        """The groups are uint8 bytes (value = byte / 255)."""
        return self.groups[0].dtype == torch.uint8

    @property
    def device(self) -> torch.device:
        """The images' torch device (one for all groups)."""
        return self.groups[0].device

    def group_channels(self) -> list[range]:
        """The channels of each group, in order."""
        return list(self._group_channels)

    def plane(self, channel: int) -> torch.Tensor:
        """Channel ``channel`` of every view as stored: a ``(V, 1, H, W)`` view of its group
        (bytes for quantised images)."""
        g, k = self._where[channel]
        return self.groups[g][:, k : k + 1]

    def sampled(self, channel: int, views: slice, boxes: Sequence[Sequence[int]] | None) -> torch.Tensor:
        """Channel ``channel`` of ``views`` as float values for sampling: ``(n, 1, H, W)``
        whose pixels in ``boxes`` hold the channel's values (float32 for bytes).

        Args:
            channel: the channel.
            views: the ``n`` views (a slice of ``0..V``).
            boxes: per view the pixel-cell box ``(u0, v0, u1, v1)`` (cells ``u0 <= u < u1``,
                ``v0 <= v < v1`` of :data:`PIXEL_CELL` pixels; empty when ``u0 >= u1`` or
                ``v0 >= v1``); float images need none.

        Returns:
            Float images read in place; for bytes, a view of the scratch plane of each view
            (one for all channels, kept in the caches), valid until a call for another channel
            of that view, whose pixels outside the boxes are unspecified (finite).
        """
        if self._parent is not None:
            parent, channels = self._parent
            return parent.sampled(channels[channel], views, boxes)
        if not self.quantised:
            return self.plane(channel)[views]
        if self._scratch is None:
            self._scratch = FloatScratch()
        planes = self._scratch.claim(self)
        g, k = self._where[channel]
        source, target = self.groups[g], planes
        if self.device.type == "cpu":  # numpy: less overhead per box
            source, target = self._host(g), self._scratch.host
        for v, box in zip(range(*views.indices(self.num_views)), boxes):
            self._convert(source[v, k], target[v, 0], v, channel, box)
        return planes if views == slice(0, self.num_views) else planes[views]

    def _host(self, g: int) -> np.ndarray:
        """Group ``g`` as a numpy array (CPU images; made once)."""
        if self._arrays[g] is None:
            self._arrays[g] = self.groups[g].numpy()
        return self._arrays[g]

    def _convert(self, source, target, view: int, channel: int, box: Sequence[int]) -> None:
        """Convert the pixels of pixel-cell ``box`` (u0, v0, u1, v1) of ``source (H, W)`` bytes
        of ``channel`` into ``target (H, W)`` float32, the view's scratch plane (numpy arrays or
        tensors), unless it holds them (a box converted for this channel since the plane
        last held another)."""
        u0, v0, u1, v1 = box
        if u0 >= u1 or v0 >= v1:
            return
        held, done = self._scratch.held.get(view, (None, []))
        if held != channel:
            done = []
            self._scratch.held[view] = channel, done
        elif any(a <= u0 and b <= v0 and u1 <= c and v1 <= d for a, b, c, d in done):
            return
        rows, cols = slice(v0 * PIXEL_CELL, v1 * PIXEL_CELL), slice(u0 * PIXEL_CELL, u1 * PIXEL_CELL)
        if isinstance(source, np.ndarray):  # one pass: numpy's float32 product of the byte and the scale
            np.multiply(source[rows, cols], BYTE_SCALE, out=target[rows, cols])
        else:
            torch.mul(source[rows, cols], float(BYTE_SCALE), out=target[rows, cols])
        done.append((u0, v0, u1, v1))

    def select(self, channels: Sequence[int]) -> "HullImages":
        """The frame's ``channels`` (in that order) as HullImages sharing these pixels and
        their cell summary (not checked again; computed, where not yet, in these images for
        the groups of ``channels`` only)."""
        out = HullImages([self.plane(c) for c in channels], check=False)
        out._parent = self, list(channels)
        return out

    def dense(self) -> torch.Tensor:
        """All channels as one ``(V, C, H, W)`` tensor of values (a copy when there are several
        groups or bytes: these as float32)."""
        dense = self.groups[0] if len(self.groups) == 1 else torch.cat(self.groups, dim=1)
        return dense.float() * float(BYTE_SCALE) if self.quantised else dense

    # ------------------------------------------------------------------ cell occupancy
    def occupied(self) -> torch.Tensor:
        """``(V, C, hc, wc)`` bool: the pixel cell holds a non-zero pixel of the channel."""
        if self._parent is not None:
            parent, channels = self._parent
            return parent.occupied()[:, channels]
        parts = [self._group_cells(g, None) for g in range(len(self.groups))]
        return parts[0] if len(parts) == 1 else torch.cat(parts, dim=1)

    def ones(self) -> torch.Tensor:
        """``(V, C)`` bool: the view's plane of the channel is 1 in every pixel (a view that
        abstains, :mod:`synthcap.vision.semantic`): its bilinear samples are all 1."""
        if self._parent is not None:
            parent, channels = self._parent
            return parent._ones_of(channels)
        return self._ones_of(range(self.num_channels))

    def _ones_of(self, channels: Sequence[int]) -> torch.Tensor:
        """:meth:`ones` of ``channels`` ``(V, len(channels))``, computed for their groups only."""
        groups = sorted({self._where[c][0] for c in channels})
        for g in groups:
            if self._ones[g] is None:
                self._group_ones(g)
        ones = self._ones[groups[0]] if len(groups) == 1 else torch.cat([self._ones[g] for g in groups], dim=1)
        first = self._group_channels[groups[0]].start
        columns = [c - first for c in channels]
        return ones if columns == list(range(ones.shape[1])) else ones[:, columns]

    def integral(self) -> torch.Tensor:
        """``(V, hc + 1, wc + 1, C)`` integral image over the pixel cells of :meth:`occupied`
        (a box of cells is empty in channel c iff its four corners sum to 0); float32, whose
        integers are exact up to 2^24 cells, for ``embedding_bag``'s weighted sums. A view of
        :meth:`integral_rows`."""
        V, C, hc, wc = self.occupied().shape
        return self.integral_rows()[:-1].view(V, hc + 1, wc + 1, C)

    def integral_rows(self, region: np.ndarray | None = None) -> torch.Tensor:
        """``(V (hc + 1) (wc + 1) + 1, C)`` float32: the rows of :meth:`integral` (C order: view,
        corner row, corner column), then one row of ones (a box test pointed at it, as
        ``(ones, 0, 0, 0)`` with signs ``+ + - -``, counts 1: never empty).

        Args:
            region: per view the box ``(u0, v0, u1, v1)`` of pixel cells ``(V, 4)`` (cells
                ``u0 <= u < u1``, ``v0 <= v < v1``) that holds every box the caller tests: the
                rows are then exact for those boxes only (bytes are summarised there alone, a
                region asked for later is added; float images are summarised whole, as checked);
                None: every cell.
        """
        if self._parent is not None:
            parent, channels = self._parent
            return parent._integral_of(channels, region)[:, channels].contiguous()
        return self._integral_of(range(self.num_channels), region)

    def _integral_of(self, channels: Sequence[int], region: np.ndarray | None) -> torch.Tensor:
        """The integral rows (all channels' columns) with those of ``channels`` exact in ``region``."""
        V, (W, H) = self.num_views, self.size
        hc, wc = -(-H // PIXEL_CELL), -(-W // PIXEL_CELL)
        if self._integral is None:
            self._integral = torch.zeros((V * (hc + 1) * (wc + 1) + 1, self.num_channels), dtype=torch.float32,
                                         device=self.device)
            self._integral[-1] = 1.0
        corners = self._integral[:-1].view(V, hc + 1, wc + 1, self.num_channels)
        for g in sorted({self._where[c][0] for c in channels}):
            cells = self._group_cells(g, region)
            if not self._filled[g]:
                a = self._group_channels[g].start
                # Sums over the cells above and left of each corner, in int32 along the channel-last
                # layout (exact in float32: integers below 2^24).
                ints = cells.permute(0, 2, 3, 1).to(torch.int32)
                corners[:, 1:, 1:, a : a + cells.shape[1]] = ints.cumsum(1, dtype=torch.int32).cumsum(2, dtype=torch.int32)
                self._filled[g] = True
        return self._integral

    def _group_cells(self, g: int, region: np.ndarray | None) -> torch.Tensor:
        """The occupancy ``(V, C_g, hc, wc)`` of group ``g``, exact in ``region`` (None: every
        cell): computed if not yet there (bytes: in the union of the regions asked for)."""
        have = self._occupancy[g]
        if have is not None and _covers(self._covered[g], region):
            return have
        if not self.quantised:
            self._summarise()
            return self._occupancy[g]
        want = region
        if have is not None and want is not None:
            want = _union(self._covered[g], want)
        self._occupancy[g], self._covered[g], self._filled[g] = _byte_cells(self.groups[g], want), want, False
        return self._occupancy[g]

    def _group_ones(self, g: int) -> None:
        """The planes of ones of group ``g`` (floats: with their summary; bytes: a sparse look,
        then the planes that pass it read whole)."""
        if not self.quantised:
            self._summarise()
            return
        kind, _, one_bits = _BITS[self.groups[g].dtype]
        bits = self._host(g) if self.device.type == "cpu" else self.groups[g].view(kind)  # numpy: fewer calls
        self._ones[g] = _planes_of_ones(bits, None, one_bits)

    def _summarise(self) -> None:
        """:meth:`_cells` of every group of float values not summarised yet (their value check),
        the first (the mattes, which the centring samples next) last, so that its pixels are
        still in the caches."""
        for g in range(len(self.groups))[::-1]:
            if self._occupancy[g] is None or self._covered[g] is not None:
                cells, self._ones[g] = self._cells(g)
                self._occupancy[g], self._covered[g], self._filled[g] = cells, None, False

    def _cells(self, g: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Checked cell occupancy ``(V, C_g, hc, wc)`` of float group ``g`` and its planes of ones
        ``(V, C_g)``, from the maxima of its pixels' bit patterns over bands of
        ``PIXEL_CELL`` rows (:func:`_checked_bands`: one pass over the pixels); a group holding
        a negative, infinite or NaN pixel gets the exact check on the values."""
        group = self.groups[g]
        kind, inf_bits, one_bits = _BITS[group.dtype]
        bits = group.view(kind)
        checked = _checked_bands(bits, inf_bits)
        if checked is not None:
            bands, top = checked
            return _occupied_cells(bands), _planes_of_ones(bits, top == one_bits, one_bits)
        lo, hi = self._check(g)
        return _band_reduce(_band_reduce(group, torch.amax, 2), torch.amax, 3) > 0, (lo == 1) & (hi == 1)

    def _check(self, g: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Per plane ``(V, C_g)`` minimum and maximum of group ``g`` (InputFormatError if a value
        is negative, infinite or NaN)."""
        group = self.groups[g]
        lo, hi = group.amin(dim=(2, 3)), group.amax(dim=(2, 3))
        bad = torch.nonzero(~((lo >= 0) & torch.isfinite(hi)).all(0)).flatten().tolist()
        if bad:
            k = bad[0]
            channel = self._where.index((g, k))
            raise InputFormatError(f"PVH images: expected finite non-negative values (probabilities), got min "
                                   f"{float(lo[:, k].min())}, max {float(hi[:, k].max())} in channel {channel}")
        return lo, hi


def _checked_bands(bits: torch.Tensor, inf_bits: int) -> tuple[torch.Tensor, torch.Tensor] | None:
    """The maxima of the bit patterns ``bits (V, C, H, W)`` (the int32 / int64 view of float32 /
    float64 pixels) over bands of ``PIXEL_CELL`` rows, ``(V, C, hc, W)`` (a partial last band at
    the bottom), and over each plane, ``(V, C)``; None if a pixel is negative, infinite or NaN
    (``inf_bits``: the pattern of +inf). One pass on the CPU (:func:`_unsigned_bands`), two
    elsewhere (:func:`_signed_bands`)."""
    return (_unsigned_bands if bits.device.type == "cpu" else _signed_bands)(bits, inf_bits)


def _unsigned_bands(bits: torch.Tensor, inf_bits: int) -> tuple[torch.Tensor, torch.Tensor] | None:
    """:func:`_checked_bands` on the CPU in one pass: the patterns read as *unsigned* integers
    (numpy), where every negative number lies above +inf and NaN, so a plane maximum below the
    pattern of +inf checks the plane."""
    unsigned = bits.numpy().view(_UNSIGNED[bits.dtype])
    V, C, H, W = unsigned.shape
    whole = H // PIXEL_CELL
    bands = np.empty((V, C, -(-H // PIXEL_CELL), W), unsigned.dtype)
    # The rows of each band folded by elementwise maxima (numpy's reduction over the middle
    # axis of (V, C, bands, PIXEL_CELL, W) is slower).
    rows, out = unsigned[:, :, : whole * PIXEL_CELL].reshape(V, C, whole, PIXEL_CELL, W), bands[:, :, :whole]
    np.maximum(rows[:, :, :, 0], rows[:, :, :, 1], out=out)
    for k in range(2, PIXEL_CELL):
        np.maximum(out, rows[:, :, :, k], out=out)
    if whole < bands.shape[2]:
        unsigned[:, :, whole * PIXEL_CELL :].max(axis=2, out=bands[:, :, whole])
    top = bands.reshape(V, C, -1).max(axis=2)
    if int(top.max()) >= inf_bits:
        return None
    # Checked: every pattern fits the signed type, whose order it keeps.
    return torch.from_numpy(bands).view(bits.dtype), torch.from_numpy(top).view(bits.dtype)


def _signed_bands(bits: torch.Tensor, inf_bits: int) -> tuple[torch.Tensor, torch.Tensor] | None:
    """:func:`_checked_bands` by torch's signed reductions (any device): the band maxima, and
    the minimum over the pixels (a second pass) for the negative numbers."""
    bands, low = _band_reduce(bits, torch.amax, 2), bits.amin()
    top = bands.amax(dim=(2, 3))
    return (bands, top) if int(low) >= 0 and int(top.max()) < inf_bits else None


def _occupied_cells(bands: torch.Tensor) -> torch.Tensor:
    """``(V, C, hc, wc)`` bool: the pixel cells whose band maxima ``bands (V, C, hc, W)`` (bit
    patterns of checked pixels) hold a non-zero value."""
    return _band_reduce(bands, torch.amax, 3) > 0


def _byte_cells(group: torch.Tensor, region: np.ndarray | None) -> torch.Tensor:
    """``(V, C, hc, wc)`` bool: the pixel cells of bytes ``group (V, C, H, W)`` that hold a
    non-zero byte, in ``region`` (per view the pixel-cell box ``(u0, v0, u1, v1)``, ``(V, 4)``;
    False elsewhere) or everywhere (None). On the
    CPU (images of a width divisible by 8) the 8 bytes of a cell's row are one 64-bit word: a
    cell is occupied when the OR of its 8 words is not 0."""
    V, C, H, W = group.shape
    if group.device.type != "cpu" or PIXEL_CELL != 8 or W % PIXEL_CELL:
        return _band_reduce(_band_reduce(group, torch.amax, 2), torch.amax, 3) > 0  # every cell
    words = group.numpy().view(np.uint64)  # (V, C, H, W / 8): a view of the bytes
    if region is None:
        return torch.from_numpy(_word_cells(words))
    cells = np.zeros((V, C, -(-H // PIXEL_CELL), W // PIXEL_CELL), bool)
    for v, (u0, v0, u1, v1) in enumerate(region.tolist()):
        if u0 < u1 and v0 < v1:
            cells[v, :, v0:v1, u0:u1] = _word_cells(words[v, :, v0 * PIXEL_CELL : v1 * PIXEL_CELL, u0:u1])
    return torch.from_numpy(cells)


def _word_cells(words: np.ndarray) -> np.ndarray:
    """``(..., ceil(h / 8), n)`` bool: the cells of ``words (..., h, n)`` (uint64, 8 bytes of one
    cell row each) holding a non-zero word, bands of ``PIXEL_CELL`` rows (a partial last band
    on its own)."""
    *outer, h, n = words.shape
    full = h // PIXEL_CELL
    cells = np.empty((*outer, -(-h // PIXEL_CELL), n), bool)
    if full:  # the rows of each band folded by elementwise ORs (a reduction over the middle axis is slower)
        bands = words[..., : full * PIXEL_CELL, :].reshape(*outer, full, PIXEL_CELL, n)
        acc = bands[..., 0, :] | bands[..., 1, :]
        for k in range(2, PIXEL_CELL):
            np.bitwise_or(acc, bands[..., k, :], out=acc)
        np.not_equal(acc, 0, out=cells[..., :full, :])
    if full * PIXEL_CELL < h:
        np.not_equal(np.bitwise_or.reduce(words[..., full * PIXEL_CELL :, :], axis=-2), 0, out=cells[..., full, :])
    return cells


def _covers(have: np.ndarray | None, want: np.ndarray | None) -> bool:
    """Whether pixel-cell region ``have`` (per view ``(u0, v0, u1, v1)``, ``(V, 4)``; None: every
    cell) holds region ``want`` (its empty boxes held by any)."""
    if have is None:
        return True
    if want is None:
        return False
    used = (want[:, 0] < want[:, 2]) & (want[:, 1] < want[:, 3])
    return bool(((have[:, :2] <= want[:, :2]).all(1) & (have[:, 2:] >= want[:, 2:]).all(1) | ~used).all())


def _union(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The per-view bounding boxes ``(V, 4)`` of pixel-cell regions ``a`` and ``b`` (empty boxes,
    ``u0 >= u1`` or ``v0 >= v1``, add nothing)."""
    boxes = np.stack([a, b])  # (2, V, 4)
    empty = (boxes[..., 0] >= boxes[..., 2]) | (boxes[..., 1] >= boxes[..., 3])
    big = np.iinfo(np.int64).max
    lo = np.where(empty[..., None], big, boxes[..., :2]).min(0)
    hi = np.where(empty[..., None], -1, boxes[..., 2:]).max(0)
    return np.concatenate([lo, hi], -1)


def _band_reduce(x: torch.Tensor, reduce, axis: int) -> torch.Tensor:
    """``reduce`` of ``x`` over bands of ``PIXEL_CELL`` along ``axis`` (a partial last band
    reduced on its own)."""
    n = x.shape[axis]
    full = n // PIXEL_CELL * PIXEL_CELL
    shape = (*x.shape[:axis], full // PIXEL_CELL, PIXEL_CELL, *x.shape[axis + 1 :])
    bands = reduce(x.narrow(axis, 0, full).reshape(shape), dim=axis + 1)
    if full < n:
        bands = torch.cat([bands, reduce(x.narrow(axis, full, n - full), dim=axis, keepdim=True)], dim=axis)
    return bands


# Every SAMPLE_STEP-th row and column of a plane whose maximum is 1 is looked at first: a plane
# of mattes or peaked beliefs has a pixel below 1 there, one that abstains has none.
SAMPLE_STEP = 32


def _planes_of_ones(bits: torch.Tensor | np.ndarray, maximum_one: torch.Tensor | None, one_bits: int) -> torch.Tensor:
    """``(V, C)`` bool: the planes of checked pixels ``bits (V, C, H, W)`` (bit patterns, or bytes;
    a tensor, or a numpy array on the host) that are 1 everywhere, given ``maximum_one (V, C)``:
    those whose largest pixel is 1 (the others are not; None: not known); a plane passing the
    sparse sample is read whole."""
    V, C = bits.shape[:2]
    ones = (bits[:, :, ::SAMPLE_STEP, ::SAMPLE_STEP] == one_bits).reshape(V, C, -1).all(-1)
    if maximum_one is not None:
        ones &= maximum_one
    passed = np.argwhere(ones) if isinstance(ones, np.ndarray) else torch.nonzero(ones).tolist()
    for v, c in passed:
        ones[v, c] = bool(bits[v, c].min() == one_bits)
    return torch.from_numpy(ones) if isinstance(ones, np.ndarray) else ones
