"""Reading Blender's UI from screenshots with numpy: widgets, text, sub-panel headers, lines.

Rectangles are [left, top, right, bottom) in screen pixels (X's origin: top-left). Nothing here
knows the kdcast panel's layout: widgets are found by the theme's fill colours, panel headers by
their disclosure chevron, text by its brightness, so the finders keep working when the panel's
layout changes.
"""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Rect:
    left: int
    top: int
    right: int
    bottom: int

    def __post_init__(self):  # plain ints, whatever numpy handed in (they go into JSON)
        for name in ("left", "top", "right", "bottom"):
            object.__setattr__(self, name, int(getattr(self, name)))

    @classmethod
    def of(cls, values):
        return cls(*(int(round(v)) for v in values))

    @property
    def width(self):
        return self.right - self.left

    @property
    def height(self):
        return self.bottom - self.top

    @property
    def centre(self):
        return ((self.left + self.right) // 2, (self.top + self.bottom) // 2)

    def crop(self, image):
        return image[self.top:self.bottom, self.left:self.right]

    def shifted(self, dx, dy):
        return Rect(self.left + dx, self.top + dy, self.right + dx, self.bottom + dy)


def _components(mask):
    """Bounding boxes [left, top, right, bottom) of the 4-connected True regions of ``mask``.

    Works on horizontal runs joined row to row with a union-find: fast enough for a UI region.
    """
    parent = []

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    runs = []           # (row, start, stop, label)
    previous = []       # runs of the row above
    for y in range(mask.shape[0]):
        row = mask[y]
        if not row.any():
            previous = []
            continue
        edges = np.flatnonzero(np.diff(np.concatenate(([0], row.view(np.int8), [0]))))
        current = []
        for start, stop in zip(edges[::2], edges[1::2]):
            label = len(parent)
            parent.append(label)
            for _, p_start, p_stop, p_label in previous:
                if p_start < stop and start < p_stop:
                    a, b = find(label), find(p_label)
                    if a != b:
                        parent[max(a, b)] = min(a, b)
            current.append((y, start, stop, label))
        runs.extend(current)
        previous = current
    boxes = {}
    for y, start, stop, label in runs:
        root = find(label)
        box = boxes.get(root)
        if box is None:
            boxes[root] = [start, y, stop, y + 1]
        else:
            box[0], box[1] = min(box[0], start), min(box[1], y)
            box[2], box[3] = max(box[2], stop), max(box[3], y + 1)
    return [Rect(*box) for box in boxes.values()]


def colour_mask(image, colours, tolerance=0):
    image = image.astype(np.int16)
    mask = np.zeros(image.shape[:2], bool)
    for colour in colours:
        mask |= (np.abs(image - np.asarray(colour, np.int16)) <= tolerance).all(axis=2)
    return mask


def widgets(image, region, colours, min_width=12, min_height=10):
    """Widgets in ``region``: the regions filled with one of the theme's widget ``colours``,
    as screen Rects, top to bottom and left to right."""
    mask = colour_mask(region.crop(image), colours)
    found = [r.shifted(region.left, region.top) for r in _components(mask)
             if r.width >= min_width and r.height >= min_height]
    return sorted(found, key=lambda r: (r.top, r.left))


def luminance(image):
    image = image.astype(np.float32)
    return 0.2126 * image[..., 0] + 0.7152 * image[..., 1] + 0.0722 * image[..., 2]


def text_mask(image, threshold=120.0, grey=None):
    """Pixels bright enough to be UI text or icons (the theme draws them light on dark); with
    ``grey``, only those whose channels differ by at most that much (text, not coloured lines)."""
    mask = luminance(image) >= threshold
    if grey is not None:
        image = image.astype(np.int16)
        mask &= (image.max(axis=2) - image.min(axis=2)) <= grey
    return mask


def _bands(mask):
    """[top, bottom) of each horizontal band of rows that hold mask pixels."""
    rows = np.concatenate(([False], mask.any(axis=1), [False]))
    edges = np.flatnonzero(np.diff(rows.view(np.int8)))
    return list(zip(edges[::2], edges[1::2]))


def glyph_rows(image, threshold=140.0, grey=40):
    """The text of a UI crop as rows of glyph bitmaps: [(top, bottom, [bytes, ...]), ...].

    A row is a band of lines with text; each glyph is the exact bitmap of one group of connected
    text pixels (letters that touch stay one group), left to right. Two crops that show the same
    texts give the same rows whatever the horizontal spacing between them; a label cut short or
    ended with an ellipsis gives a different glyph sequence.
    """
    mask = text_mask(image, threshold, grey)
    rows = []
    for top, bottom in _bands(mask):
        band = mask[top:bottom]
        glyphs = []
        for box in sorted(_components(band), key=lambda r: (r.left, r.top)):
            bitmap = np.ascontiguousarray(band[:, box.left:box.right])
            glyphs.append((box.left, bitmap.shape, bitmap.tobytes()))
        merged = []
        for left, shape, data in glyphs:  # an "i" and its dot, a ":" are one glyph
            if merged and left < merged[-1][0] + merged[-1][1][1] and left >= merged[-1][0]:
                continue
            merged.append((left, shape, data))
        rows.append((int(top), int(bottom), [(shape, data) for _, shape, data in merged]))
    return rows


def row_text_width(image, threshold=120.0):
    """Total width of the text pixels' columns in a crop (how much text is shown)."""
    return int(text_mask(image, threshold).any(axis=0).sum())


def chevrons(image, region, threshold=90.0):
    """Panel disclosure chevrons in ``region``: [(Rect, is_open)], top to bottom.

    Blender draws a thin ">" before a closed panel's title and a "v" before an open one. Both
    are found among the text-coloured shapes as thin, symmetric, two-stroke polylines.
    """
    crop = region.crop(image)
    mask = text_mask(crop, threshold)
    found = []
    for box in _components(mask):
        if not (4 <= box.width <= 14 and 4 <= box.height <= 14):
            continue
        shape = mask[box.top:box.bottom, box.left:box.right]
        if shape.sum() > 3 * max(box.width, box.height):
            continue  # a filled shape (a letter or an icon), not two thin strokes
        kind = _chevron_kind(shape)
        if kind is not None:
            found.append((box.shifted(region.left, region.top), kind == "open"))
    return sorted(found, key=lambda item: item[0].top)


def _chevron_kind(shape):
    height, width = shape.shape
    if height > width:  # ">": each row's ink moves right to the middle row, then back
        xs = [np.flatnonzero(row).mean() for row in shape if row.any()]
        if len(xs) < 4:
            return None
        peak = int(np.argmax(xs))
        if 0 < peak < len(xs) - 1 and xs[0] < xs[peak] - 1.5 and xs[-1] < xs[peak] - 1.5:
            return "closed"
    elif width > height:  # "v": each column's ink moves down to the middle column, then back
        ys = [np.flatnonzero(col).mean() for col in shape.T if col.any()]
        if len(ys) < 4:
            return None
        peak = int(np.argmax(ys))
        if 0 < peak < len(ys) - 1 and ys[0] < ys[peak] - 1.5 and ys[-1] < ys[peak] - 1.5:
            return "open"
    return None


def changed(before, after, rect=None, tolerance=8):
    """Mask of pixels that changed by more than ``tolerance`` in some channel."""
    if rect is not None:
        before, after = rect.crop(before), rect.crop(after)
    return (np.abs(before.astype(np.int16) - after.astype(np.int16)) > tolerance).any(axis=2)


def sample_line(start, end, step=3.0, margin=0.15):
    """Points along the segment start -> end (leaving ``margin`` of it out at both ends)."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    length = float(np.linalg.norm(end - start))
    count = max(int(length * (1 - 2 * margin) / step) + 1, 2)
    ts = np.linspace(margin, 1 - margin, count)
    return start[None, :] + ts[:, None] * (end - start)[None, :]


def nearest_pixels(image, points, radius=1):
    """For each (x, y): the (2r+1)^2 pixels around it, as an (N, k, 3) array."""
    height, width = image.shape[:2]
    offsets = [(dx, dy) for dy in range(-radius, radius + 1) for dx in range(-radius, radius + 1)]
    out = np.zeros((len(points), len(offsets), 3), np.uint8)
    for i, (x, y) in enumerate(points):
        for j, (dx, dy) in enumerate(offsets):
            px, py = int(round(x)) + dx, int(round(y)) + dy
            if 0 <= px < width and 0 <= py < height:
                out[i, j] = image[py, px]
    return out
