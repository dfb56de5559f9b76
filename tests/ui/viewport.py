"""Where things land in the 3D Viewport's pixels, and what colour they show there."""

import colorsys

import numpy as np

import screen
from screen import Rect

# Corners of a box as bits (x, y, z) and the 12 edges joining corners one bit apart.
CORNER_BITS = np.array([[(i >> axis) & 1 for axis in range(3)] for i in range(8)], float)
BOX_EDGES = [(a, a | (1 << axis)) for a in range(8) for axis in range(3) if not a & (1 << axis)]
SHRINK_PER_LEVEL = 0.99  # how kdcast draws a node box of depth d: 0.99^d of its size


class Viewport:
    """The unobstructed part of the 3D Viewport: its main region minus what overlaps it (the
    sidebar, the toolbar, the navigation gizmos and the view name in the corners)."""

    def __init__(self, window):
        self.window = window
        layout = window.call("window_layout")
        area = next(a for a in layout["areas"] if a["type"] == "VIEW_3D")
        self.rect = Rect.of(area["regions"]["WINDOW"])
        sidebar = Rect.of(area["regions"]["UI"])
        tools = Rect.of(area["regions"]["TOOLS"])
        right = sidebar.left if sidebar.width > 1 else self.rect.right
        self.blocked = [sidebar, tools,
                        Rect(right - 130, self.rect.top, right, self.rect.top + 260),
                        Rect(self.rect.left, self.rect.top, self.rect.left + 360,
                             self.rect.top + 70)]

    def clear(self, x, y, margin=4):
        if not (self.rect.left + margin <= x < self.rect.right - margin and
                self.rect.top + margin <= y < self.rect.bottom - margin):
            return False
        return not any(b.left - margin <= x < b.right + margin and
                       b.top - margin <= y < b.bottom + margin for b in self.blocked)

    def clear_mask(self, margin=4):
        """clear() for every pixel of the main region, as a boolean array of its shape."""
        mask = np.zeros((self.rect.height, self.rect.width), bool)
        mask[margin:-margin, margin:-margin] = True
        for b in self.blocked:
            top, left = max(b.top - margin - self.rect.top, 0), max(b.left - margin - self.rect.left, 0)
            mask[top:max(b.bottom + margin - self.rect.top, 0),
                 left:max(b.right + margin - self.rect.left, 0)] = False
        return mask

    def project(self, points):
        return self.window.call("project", [list(map(float, p)) for p in points])


def drawn_box_corners(lower, upper, depth):
    """The 8 corners of a node box as kdcast draws it (shrunk about its centre)."""
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    centre, half = 0.5 * (lower + upper), 0.5 * (upper - lower) * SHRINK_PER_LEVEL ** depth
    return centre + (2 * CORNER_BITS - 1) * half


def edge_samples(viewport, boxes, step=4.0, min_length=4.0, margin=0.15):
    """Screen points along the unobstructed edges of ``boxes`` ([lower, upper, depth] lists):
    {depth: (N, 2) array}, leaving ``margin`` of each edge out at both ends (where edges of
    other boxes meet it). Edges shorter than ``min_length`` pixels are left out: a line that
    projects to a dot draws nothing (the tree has zero-width boxes around flat geometry)."""
    corners = [drawn_box_corners(lo, hi, d) for lo, hi, d in boxes]
    flat = viewport.project([c for box in corners for c in box])
    samples = {}
    for index, (_, _, depth) in enumerate(boxes):
        projected = flat[8 * index:8 * index + 8]
        for a, b in BOX_EDGES:
            if projected[a] is None or projected[b] is None:
                continue
            if np.hypot(*np.subtract(projected[a], projected[b])) < min_length:
                continue
            for x, y in screen.sample_line(projected[a], projected[b], step=step, margin=margin):
                if viewport.clear(x, y):
                    samples.setdefault(depth, []).append((x, y))
    return {depth: np.array(points) for depth, points in samples.items()}


def hsv_array(pixels):
    """HSV (0-1) of uint8 RGB pixels of any shape (..., 3)."""
    rgb = np.asarray(pixels, float) / 255.0
    value = rgb.max(axis=-1)
    spread = value - rgb.min(axis=-1)
    saturation = np.where(value > 0, spread / np.maximum(value, 1e-9), 0.0)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    safe = np.maximum(spread, 1e-9)
    hue = np.where(value == r, (g - b) / safe, np.where(value == g, 2.0 + (b - r) / safe,
                                                         4.0 + (r - g) / safe))
    return np.stack([(hue / 6.0) % 1.0, saturation, value], axis=-1)


def colour_match(pixels, colour, hue_tolerance=0.06, min_saturation=0.45):
    """For (N, k, 3) neighbourhoods: whether any pixel of each shows ``colour`` (RGB 0-1),
    i.e. has its hue and is saturated and bright enough to be a drawn line. (N,) bool."""
    hue = colorsys.rgb_to_hsv(*colour[:3])[0]
    h, s, v = np.moveaxis(hsv_array(pixels), -1, 0)
    distance = np.abs(h - hue) % 1.0
    distance = np.minimum(distance, 1.0 - distance)
    return ((distance <= hue_tolerance) & (s >= min_saturation) & (v > 0.3)).any(axis=-1)
