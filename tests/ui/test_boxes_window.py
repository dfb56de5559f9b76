"""Show Bounding Boxes (issue 13 item 1): the tree's boxes appear in the viewport where they
project, in their depth colours, in Solid (the default), X-ray and Wireframe shading."""

import numpy as np
import pytest

import screen
from screen import Rect
from viewport import Viewport, colour_match, edge_samples
from waiting import wait_for

SCENE_MESHES = ["Ball", "Box", "Floor"]


@pytest.fixture(scope="module")
def boxes_shown(window, sidebar):
    def shot(name):
        window.pointer_away()
        image = window.wait_until_still()
        window.save(image, "boxes-" + name)
        return image

    window.call("reset_scene", "the_scene")
    window.call("set_view", rotation=(58.0, 0.0, 32.0), location=(0.0, 0.0, 0.6), distance=11.0)
    sidebar.press("kdcast.build_tree")
    wait_for(lambda: window.call("session")["has_tree"], what="the tree")
    window.call("hide", SCENE_MESHES)
    bare = {}
    for mode in SHADINGS:
        window.call("shading", **SHADINGS[mode])
        bare[mode] = shot("no-boxes-" + mode)
    window.call("shading", **SHADINGS["solid"])
    window.call("hide", SCENE_MESHES, False)
    mark = window.log_mark()
    sidebar.press("kdcast.show_boxes")
    wait_for(lambda: window.call("box_objects"), what="the box objects")
    with_meshes = shot("with-meshes")
    viewport = Viewport(window).rect
    readme = Rect(viewport.left + 200, viewport.top + 150, viewport.right - 260,
                  viewport.bottom - 80).crop(with_meshes)
    window.save(readme, "readme-boxes-in-the-viewport")
    window.readme_shot(readme, "boxes")
    window.call("hide", SCENE_MESHES)
    return dict(bare=bare, reports=window.reports(mark), boxes=window.call("tree_boxes"),
                colours={o["depth"]: o["color"] for o in window.call("box_objects")},
                viewport=Viewport(window))


SHADINGS = {
    "solid": dict(type="SOLID", show_xray=False),
    "xray": dict(type="SOLID", show_xray=True),
    "wireframe": dict(type="WIREFRAME"),
}


@pytest.mark.parametrize("mode", list(SHADINGS))
def test_boxes_show_where_they_project_in_their_depth_colour(window, boxes_shown, shot, mode):
    window.call("shading", **SHADINGS[mode])
    after = shot("boxes-" + mode)
    before = boxes_shown["bare"][mode]
    colours = boxes_shown["colours"]
    samples = edge_samples(boxes_shown["viewport"], boxes_shown["boxes"])
    assert sum(len(p) for p in samples.values()) > 200, "too few box edges on screen to judge"
    own, any_colour, total = {}, 0, 0
    for depth, points in sorted(samples.items()):
        near_after = screen.nearest_pixels(after, points)
        near_before = screen.nearest_pixels(before, points)
        changed = (np.abs(near_after.astype(int) - near_before.astype(int)) > 30).any(axis=2)
        drawn = changed.any(axis=1).mean()
        assert drawn >= 0.9, "depth {}: lines at only {:.0%} of the places its boxes project " \
                             "to ({} points)".format(depth, drawn, len(points))
        own[depth] = colour_match(near_after, colours[depth]).mean()
        any_colour += np.logical_or.reduce([colour_match(near_after, c)
                                            for c in colours.values()]).sum()
        total += len(points)
    report = ", ".join("d{}: {:.0%}".format(d, f) for d, f in sorted(own.items()))
    # Lines are coloured, not the theme's black: nearly everywhere some level's colour shows,
    # every level's own colour shows along its edges (where levels crowd, the deeper ones are
    # drawn over the others: without a depth test in X-ray and Wireframe, over most of them),
    # and the big shallow boxes are plainly in theirs.
    assert any_colour / total >= 0.8, "only {:.0%} of the box edges show a level's colour" \
                                      .format(any_colour / total)
    assert min(own.values()) >= 0.1, "levels' own colours along their edges: " + report
    assert min(f for d, f in own.items() if d <= 3) >= 0.6, report

def test_boxes_draw_nothing_elsewhere(window, boxes_shown, shot):
    """New pixels are box lines: away from every projected edge the view is unchanged."""
    after = shot("boxes-solid")
    before = boxes_shown["bare"]["solid"]
    viewport = boxes_shown["viewport"]
    samples = edge_samples(viewport, boxes_shown["boxes"], step=1.0, min_length=0.0,
                           margin=0.0)
    near_line = np.zeros(after.shape[:2], bool)
    for points in samples.values():
        for x, y in np.rint(points).astype(int):
            near_line[max(y - 3, 0):y + 4, max(x - 3, 0):x + 4] = True
    region = viewport.rect
    changed = screen.changed(before, after, region, tolerance=30)
    allowed = region.crop(near_line)
    clear = viewport.clear_mask()
    stray = changed & ~allowed & clear
    if stray.sum() > 0.002 * clear.sum():
        marked = region.crop(after).copy()
        marked[stray] = (255, 0, 255)
        window.save(marked, "boxes-stray-pixels")
    assert stray.sum() <= 0.002 * clear.sum(), "{} changed pixels away from the box edges" \
                                               .format(int(stray.sum()))


def test_show_bounding_boxes_reports_what_it_drew(window, boxes_shown):
    boxes = window.call("box_objects")
    assert boxes and all(b["loose_edges"] == b["edges"] for b in boxes)
    count = sum(b["edges"] for b in boxes) // 12
    assert any(str(count) in message.replace(",", "") for message in boxes_shown["reports"])
