"""A change in the scene marks the panel's results out of date, and the next action rebuilds
(issue 13 item 4)."""

from waiting import wait_for


def out_of_date_shown(window):
    return [t for t in window.call("panel_texts") if t.startswith("Out of date")]


def test_moving_an_object_marks_the_panel_and_the_next_action_rebuilds(window, sidebar, shot):
    window.call("reset_scene", "the_scene")
    sidebar.press("kdcast.build_tree")
    built = wait_for(lambda: window.call("session")["stats"], what="the tree")
    before = sidebar.content().crop(sidebar.look())
    assert not out_of_date_shown(window)
    window.call("move", "Box", (-1.5, 1.0, 0.5))  # as a grab in the viewport would
    wait_for(lambda: out_of_date_shown(window), timeout=10, what="the panel to say so",
             finding=True)
    image = shot("out-of-date")
    assert (sidebar.content().crop(image) != before).any(), "the panel looks as before"
    assert "Box" in window.call("session")["out_of_date"]
    sidebar.press("kdcast.show_boxes")  # the next action rebuilds the tree first
    wait_for(lambda: window.call("session")["out_of_date"] is None, timeout=30,
             what="the rebuild", finding=True)
    shot("rebuilt")
    assert not out_of_date_shown(window)
    assert window.call("session")["stats"]["triangles"] == built["triangles"]
