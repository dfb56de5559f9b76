"""What the panel says about the session itself: a background build's progress, and results
that no longer describe the scene (scene_changes.py marks them; this module words it)."""

import textwrap

from . import build_params, session

WRAP = 24  # characters per line (beside an icon) that fit the sidebar at its default width


def out_of_date(context):
    """Why the session's tree and results do not describe the scene now, or None."""
    state = session.state()
    if state.tree is None:
        return state.out_of_date
    if state.scene_name != context.scene.name:
        return "built for scene '{}'".format(state.scene_name)
    if state.out_of_date:
        return state.out_of_date
    if state.build_settings != build_params.tree_key(context.scene.kdcast):
        return "the build settings changed"
    return None


def is_current(context):
    return out_of_date(context) is None


def _lines(layout, text, icon):
    for i, line in enumerate(textwrap.wrap(text, WRAP)):
        layout.label(text=line, icon=icon if i == 0 else "BLANK1")


def draw(layout, context):
    """The build's progress while it runs, else a warning when the results are out of date.
    Returns whether the results shown below describe the scene (for ``layout.active``)."""
    state = session.state()
    if state.build_progress is not None:
        text = "Building the tree: {:.0f} %".format(100 * state.build_progress)
        if hasattr(layout, "progress"):  # Blender 4.0+
            layout.progress(factor=state.build_progress, text=text)
        else:
            layout.label(text=text, icon="TIME")
        layout.label(text="Esc cancels the build", icon="BLANK1")
        return state.tree is not None and out_of_date(context) is None
    reason = out_of_date(context)
    if reason is None:
        return True
    col = layout.column(align=True)
    col.alert = True
    _lines(col, "Out of date: {}.".format(reason), "ERROR")
    _lines(col, "The next action rebuilds the tree.", "BLANK1")
    return False
