"""Scene changes that leave the session's results out of date, seen as they happen.

A depsgraph handler notices what a fresh export would notice, cheaply: a user object's geometry
or transform changed, or objects were added, deleted, hidden or shown (the set of rendered
objects differs from the one the tree was built over). It then

- marks the session out of date (``state.out_of_date``, the reason the panel shows; the tree's
  statistics and the preview's FPS stay visible, marked as describing the previous scene), and
- takes away what no longer lies where it is drawn: the picked triangle's and the collisions'
  highlights and their panel lines (live collision mode keeps its own up to date).

Nothing is rebuilt here: the next action (a preview, a pick, boxes, a report) finds the tree
stale through scene_tree.current() and rebuilds it. Loading a file starts a fresh session
(session.py). Selecting a face from Select Triangle changes the mesh's selection flags, which
the depsgraph reports as a geometry update: pick.py names such objects in ``own_updates``.
"""

import bpy

from . import collisions, pick, session
from .export import rendered_objects
from .owned import is_owned


def _changed_objects(depsgraph, state):
    """Names of user objects whose geometry or transform this update changed (kdcast's own
    selection of a picked face excepted, once)."""
    names = set()
    for update in depsgraph.updates:
        if not isinstance(update.id, bpy.types.Object):
            continue
        original = update.id.original
        if is_owned(original):
            continue
        if update.is_updated_transform:
            names.add(original.name)
        elif update.is_updated_geometry:
            if original.name in state.own_updates:
                state.own_updates.discard(original.name)
            else:
                names.add(original.name)
    return names


def change_reason(depsgraph, state):
    """Why this depsgraph update makes the session's results out of date, or None."""
    changed = _changed_objects(depsgraph, state)
    if state.scene_objects is not None:
        now = rendered_objects(depsgraph.view_layer)
        added, removed = now - state.scene_objects, state.scene_objects - now
        if removed and not now:
            return "every object was deleted or hidden"
        if removed:
            return "'{}' was deleted or hidden".format(sorted(removed)[0]) if len(removed) == 1 \
                else "{} objects were deleted or hidden".format(len(removed))
        if added:
            return "'{}' was added or shown".format(sorted(added)[0]) if len(added) == 1 \
                else "{} objects were added or shown".format(len(added))
    if changed:
        return "'{}' changed".format(sorted(changed)[0]) if len(changed) == 1 \
            else "{} objects changed".format(len(changed))
    return None


def _has_results(state):
    return state.tree is not None or state.last_pick is not None \
        or state.last_collision is not None


@bpy.app.handlers.persistent
def _on_depsgraph_update(scene, depsgraph=None):
    state = session.state()
    if depsgraph is None:
        return
    if state.build_progress is not None:  # the build works on the scene as it was at its start
        changed = _changed_objects(depsgraph, state)
        if changed and state.changed_while_building is None:
            state.changed_while_building = "'{}' changed during the build".format(
                sorted(changed)[0])
    if not _has_results(state):
        return
    try:
        reason = change_reason(depsgraph, state)
    except ReferenceError:  # a datablock went away while we looked
        reason = "the scene changed"
    if reason is None:
        return
    if state.out_of_date is None:
        state.out_of_date = reason
    # Overlays are removed from a timer: a depsgraph handler must not edit bpy data.
    if not bpy.app.timers.is_registered(_take_away_highlights):
        bpy.app.timers.register(_take_away_highlights, first_interval=0.0)


def _take_away_highlights():
    state = session.state()
    if state.out_of_date is None:
        return None  # rebuilt meanwhile: the results are current again
    if state.last_pick is not None or bpy.data.objects.get(pick.PICK_OVERLAY) is not None:
        pick.clear()
    live = any(s.kdcast.collision_live for s in bpy.data.scenes)
    if not live and (state.last_collision is not None
                     or bpy.data.objects.get(collisions.COLLISION_OVERLAY) is not None):
        collisions.clear()
    for window in bpy.context.window_manager.windows:
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()
    return None


def register():
    if _on_depsgraph_update not in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.append(_on_depsgraph_update)


def unregister():
    if _on_depsgraph_update in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.remove(_on_depsgraph_update)
    if bpy.app.timers.is_registered(_take_away_highlights):
        bpy.app.timers.unregister(_take_away_highlights)
