"""The preview's Cost shading: what a cost render tells (no bpy).

A cost render (kdcast.render(..., shading="cost", return_counts=True)) colours each pixel by the
work its camera ray did in the tree. ``summary`` turns its kdcast.RenderCounts into the numbers the
panel, the report and the headless scripts show: the counter and its colour range (the legend's
two ends), the mean and 99th percentile per pixel, and the SAH cost the builder predicted
(``stats["sah_cost"]``) next to the measured mean of K_T * nodes + K_I * tests over the camera
rays that entered the tree. ``legend_rgb`` draws the legend as an image with its numbers.
"""

import numpy as np

from .build_params import AUTO, FIXED

# The Counter setting: kdcast's cost names -> (label, description, unit of one pixel's number).
COUNTER_TEXTS = {
    "nodes": ("Nodes", "Interior nodes each camera ray stepped through", "nodes"),
    "leaves": ("Leaves", "Leaves each camera ray visited (empty ones too)", "leaves"),
    "tests": ("Triangle Tests", "Ray-triangle tests each camera ray did", "tests"),
    "sah": ("SAH Cost", "Nodes and triangle tests of each camera ray weighed by the tree's Node "
                        "Cost and Triangle Cost: the cost the build minimised", "SAH cost"),
}

# What each number of the panel means (its tooltip), and the report's explanation.
EXPLANATIONS = {
    "legend": "Colour of a pixel: its camera ray's count on this scale, viridis from dark purple "
              "(the left number) to yellow (the right number or more). Automatic range: 0 to the "
              "99th percentile of the pixels, so a few extreme rays do not wash out the rest",
    "mean": "Mean over the preview's pixels of the chosen count (rays that miss the tree's box "
            "count 0)",
    "p99": "99th percentile over the preview's pixels: 1 pixel in 100 costs more",
    "predicted": "SAH cost the builder predicted (stats['sah_cost']): the expected "
                 "K_T x nodes + K_I x leaf tests of a random ray through the tree's box, with no "
                 "early stop at a hit. A leaf test takes a block of triangles together (the build's "
                 "leaf_block, 4 by default), so this runs below a count of every triangle; the "
                 "report also gives the prediction per triangle test",
    "measured": "Measured mean of K_T x nodes + K_I x tests over this view's camera rays that "
                "entered the tree's box: closest hits stop early and camera rays are not random, "
                "so the two differ; the gap shows how far the SAH's assumptions are from this view",
}


def counter_name(item):
    """'TESTS' (the Counter setting's enum item) -> 'tests'."""
    return item.lower()


def cost_range(settings):
    """kdcast.render's cost_range: None (0 .. the 99th percentile) or (0, the fixed top)."""
    if getattr(settings, "cost_range_mode", AUTO) == FIXED:
        return (0.0, float(settings.cost_range_top))
    return None


def summary(counts, tree_stats=None, accelerator="KDTREE", range_given=False):
    """The JSON-ready summary of a cost render's kdcast.RenderCounts.

    tree_stats: the kd-tree's stats (for the predicted SAH cost); the linear list has none.
    range_given: the colour range was the Fixed top, not the automatic one.
    """
    statistics = counts.statistics
    counter = counts.cost
    chosen = statistics[counter]
    low, high = counts.cost_range
    sah = statistics["sah"]
    kd = bool(tree_stats) and accelerator == "KDTREE"
    predicted = tree_stats.get("sah_cost") if kd else None
    # The same prediction in the counters' units (every triangle a test), where the tree has it
    # (an instanced scene's top level does not).
    per_ray = None
    if kd and tree_stats.get("expected_nodes") is not None:
        nodes, tests = float(tree_stats["expected_nodes"]), float(tree_stats["expected_tests"])
        per_ray = {"nodes": nodes, "tests": tests,
                   "sah": counts.traversal_cost * nodes + counts.intersection_cost * tests}
    return {
        "counter": counter,
        "unit": COUNTER_TEXTS[counter][2],
        "range": [float(low), float(high)],
        "range_given": bool(range_given),
        "mean": chosen["mean"],
        "p99": chosen["p99"],
        "max": chosen["max"],
        "pixels": statistics["pixels"],
        "entered": statistics["entered"],
        "sah_predicted": predicted,
        "predicted_per_ray": per_ray,
        "sah_measured": sah["mean_entered"],
        "traversal_cost": counts.traversal_cost,
        "intersection_cost": counts.intersection_cost,
        "accelerator": accelerator,
        "per_pixel": {name: dict(statistics[name]) for name in ("nodes", "leaves", "tests", "sah")},
    }


def number(value):
    """A legend or panel number: whole numbers as such, others to three significant digits (no
    exponent: SAH costs run into the thousands)."""
    if value is None:
        return "—"
    value = float(value)
    if value.is_integer() or abs(value) >= 100:
        return "{:.0f}".format(value)
    return "{:.3g}".format(value)


def _report_number(value):
    """A report cell: four significant digits, or "—" where there is no number."""
    return "—" if value is None else "{:.4g}".format(value)


def markdown(cost):
    """The report's "Cost view" section (lines) of a summary."""
    low, high = cost["range"]
    lines = ["", "## Cost view", "",
             "Counter **{}** per pixel (camera rays only; shadow rays are not counted), colour "
             "scale viridis from {} (dark purple) to {} (yellow){}.".format(
                 cost["unit"], number(low), number(high),
                 "" if cost.get("range_given") else ", automatic: 0 .. the 99th percentile"), "",
             "| per pixel | mean | 99th percentile | max | mean over rays that entered the tree "
             "| the SAH's prediction for a random ray through the tree |",
             "|---|---|---|---|---|---|"]
    per_ray = cost.get("predicted_per_ray") or {}
    for name, values in cost["per_pixel"].items():
        lines.append("| {} | {:.4g} | {:.4g} | {:.4g} | {} | {} |".format(
            COUNTER_TEXTS[name][2], values["mean"], values["p99"], values["max"],
            _report_number(values["mean_entered"]), _report_number(per_ray.get(name))))
    lines += ["", "{} of {} camera rays entered the tree's box. SAH cost: predicted by the builder "
                  "{}, measured over those rays {} (K_T = {}, K_I = {}).".format(
                      cost["entered"], cost["pixels"], _report_number(cost["sah_predicted"]),
                      _report_number(cost["sah_measured"]),
                      number(cost["traversal_cost"]), number(cost["intersection_cost"])),
              "", "- predicted: " + EXPLANATIONS["predicted"] + "; per triangle test, in the "
              "measured number's units: {}.".format(_report_number(per_ray.get("sah"))),
              "- measured: " + EXPLANATIONS["measured"] + "."]
    return lines


def legend_colours(colour_map, steps):
    """(steps, 3) colours sampled evenly from the colour map's first to its last entry."""
    table = np.asarray(colour_map, np.float32)
    return table[np.round(np.linspace(0, len(table) - 1, steps)).astype(int)]


def legend_segments(colour_map, segments, size=32):
    """``segments`` square (size, size, 4) RGBA float images that side by side show the colour map
    from its first to its last entry: the panel's legend, as icons."""
    ramp = legend_colours(colour_map, segments * size)
    images = []
    for k in range(segments):
        rgba = np.ones((size, size, 4), np.float32)
        rgba[:, :, :3] = ramp[k * size:(k + 1) * size][None, :, :]
        images.append(rgba)
    return images


# A 3 x 5 pixel font for the legend's numbers (rows top to bottom, '#' = ink).
_GLYPHS = {
    "0": ("###", "#.#", "#.#", "#.#", "###"), "1": (".#.", "##.", ".#.", ".#.", "###"),
    "2": ("###", "..#", "###", "#..", "###"), "3": ("###", "..#", "###", "..#", "###"),
    "4": ("#.#", "#.#", "###", "..#", "..#"), "5": ("###", "#..", "###", "..#", "###"),
    "6": ("###", "#..", "###", "#.#", "###"), "7": ("###", "..#", "..#", "..#", "..#"),
    "8": ("###", "#.#", "###", "#.#", "###"), "9": ("###", "#.#", "###", "..#", "###"),
    ".": ("...", "...", "...", "...", ".#."), "-": ("...", "...", "###", "...", "..."),
    "—": ("...", "...", "###", "...", "..."),
}


def _text(image, text, x, y, scale, colour):
    """Draws ``text`` into image (rows top to bottom) with its top-left corner at (x, y)."""
    for character in text:
        glyph = _GLYPHS.get(character)
        if glyph is not None:
            for row, line in enumerate(glyph):
                for column, ink in enumerate(line):
                    if ink == "#":
                        top, left = y + row * scale, x + column * scale
                        image[top:top + scale, left:left + scale] = colour
        x += 4 * scale


def text_width(text, scale):
    return max(0, 4 * scale * len(text) - scale)


def legend_rgb(colour_map, low, high, width=512, bar_height=32, scale=3):
    """The legend as a (height, width, 3) float image, row 0 at the top: the colour bar, and under
    its two ends the numbers they stand for (what a pixel of that colour counted)."""
    margin = 4 * scale
    text_height = 5 * scale
    height = bar_height + 3 * margin + text_height
    image = np.ones((height, width, 3), np.float32)
    bar = legend_colours(colour_map, width - 2 * margin)
    image[margin:margin + bar_height, margin:width - margin] = bar[None, :, :]
    ink = np.zeros(3, np.float32)
    top = margin + bar_height + margin
    low_text, high_text = number(low), number(high)
    _text(image, low_text, margin, top, scale, ink)
    _text(image, high_text, width - margin - text_width(high_text, scale), top, scale, ink)
    return image
