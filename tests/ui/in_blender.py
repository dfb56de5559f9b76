"""What the window tests ask the running Blender (through window_channel.py): set-up and inspection.

Everything here runs on Blender's main thread and returns plain JSON values. Screen coordinates
are X's: origin at the window's top-left pixel, y growing downwards (Blender's own y grows up).
The functions prepare scenes and views and report state; none of them presses the add-on's
buttons: the tests do that with the mouse and the keyboard.
"""

import os
import sys

import bpy
import numpy as np
from bpy_extras import view3d_utils
from mathutils import Euler, Vector

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
for folder in (os.path.join(REPO, "tests", "blender"), os.path.join(REPO, "blender_scripts")):
    if folder not in sys.path:
        sys.path.insert(0, folder)

ADDON = "kdcast_blender"  # the folder name inside dist/kdcast_addon.zip


def addon():
    return sys.modules[ADDON]


# --- the window ----------------------------------------------------------------------------

def _window():
    return bpy.context.window_manager.windows[0]


def _screen_rect(x, y, width, height):
    """Blender's (x, y from the bottom, width, height) -> [left, top, right, bottom) in X's pixels."""
    window_height = _window().height
    return [int(x), int(window_height - (y + height)), int(x + width), int(window_height - y)]


def window_layout():
    """The window size and every area's and region's screen rectangle."""
    window = _window()
    areas = []
    for index, area in enumerate(window.screen.areas):
        areas.append(dict(index=index, type=area.type,
                          rect=_screen_rect(area.x, area.y, area.width, area.height),
                          regions={region.type: _screen_rect(region.x, region.y, region.width,
                                                             region.height)
                                   for region in area.regions}))
    return dict(width=window.width, height=window.height, areas=areas,
                addon_enabled=ADDON in bpy.context.preferences.addons,
                version=bpy.app.version_string)


def _area(kind="VIEW_3D"):
    return next(a for a in _window().screen.areas if a.type == kind)


def _region(area, kind="WINDOW"):
    return next(r for r in area.regions if r.type == kind)


def _redraw():
    """Redraw the 3D Viewport (its sidebar shows the session, which no notifier covers)."""
    for area in _window().screen.areas:
        if area.type == "VIEW_3D":
            area.tag_redraw()


def theme():
    """The colours the screen analysis looks for (0-255 sRGB, as the UI draws them)."""
    preferences = bpy.context.preferences
    ui = preferences.themes[0].user_interface

    def rgb(colour):
        return [int(round(255 * c)) for c in colour[:3]]

    widgets = {name: dict(inner=rgb(getattr(ui, name).inner), text=rgb(getattr(ui, name).text))
               for name in ("wcol_tool", "wcol_num", "wcol_numslider", "wcol_option",
                            "wcol_toggle", "wcol_menu", "wcol_text", "wcol_regular")}
    space = preferences.themes[0].view_3d.space
    return dict(widgets=widgets, panel_header=rgb(space.panelcolors.header),
                panel_back=rgb(space.panelcolors.back), tab_active=rgb(space.tab_active),
                tab_inactive=rgb(space.tab_inactive), ui_scale=preferences.system.ui_scale,
                pixel_size=preferences.system.pixel_size)


def clipboard(replace_with=None):
    """The window manager's clipboard (what Ctrl+C over a button copied), then replaced by
    ``replace_with`` when given."""
    wm = bpy.context.window_manager
    copied = wm.clipboard
    if replace_with is not None:
        wm.clipboard = replace_with
    return copied


# --- scenes --------------------------------------------------------------------------------

_original_area_types = {}


def reset_scene(kind="the_scene", goal=1000):
    """A fresh scene of ``kind`` with default kdcast settings and an empty kdcast session.

    kinds: "empty", "cube" (Blender's default cube with its default material, camera and light),
    "the_scene" (tests/blender/scenes.py: floor, red box, green ball, camera, light), "goal"
    (the built-in GOAL scene, blender_scripts/goal_scene.py) and "scatter" (scenes.pebble_scatter:
    a geometry-nodes scatter of one mesh, an instanced scene).
    """
    import scenes  # tests/blender/scenes.py
    module = addon()
    module.collisions.set_live(False)
    if bpy.context.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    for collection in (bpy.data.objects, bpy.data.meshes, bpy.data.curves, bpy.data.materials,
                       bpy.data.cameras, bpy.data.lights, bpy.data.collections,
                       bpy.data.images, bpy.data.texts, bpy.data.node_groups):
        if len(collection):
            bpy.data.batch_remove(list(collection))
    scene = bpy.context.scene
    settings = scene.kdcast
    for prop in settings.bl_rna.properties:
        if prop.identifier not in {"rna_type", "name"}:
            settings.property_unset(prop.identifier)
    scene.render.resolution_x, scene.render.resolution_y = 1920, 1080
    scene.render.resolution_percentage = 100
    scene.camera = None
    module.session.reset()
    for index, kind_before in list(_original_area_types.items()):
        _window().screen.areas[index].type = kind_before
    _original_area_types.clear()
    shading = _area().spaces.active.shading
    shading.type, shading.color_type, shading.show_xray = "SOLID", "MATERIAL", False
    info = {}
    if kind == "cube":
        material = bpy.data.materials.new("Material")  # Blender's default: 0.8 grey
        cube = scenes.assign(scenes.cube("Cube", size=2.0), material)
        scenes.camera(location=(7.36, -6.93, 4.96), target=(0.0, 0.0, 0.0), lens=50.0)
        scenes.point_light(location=(4.08, 1.0, 5.9))
        info["objects"] = [cube.name]
    elif kind == "the_scene":
        info["objects"] = sorted(o.name for o in scenes.the_scene().values())
    elif kind == "goal":
        import goal_scene
        built = goal_scene.build_goal_scene(goal, scene)
        info["objects"] = sorted(built["objects"])
    elif kind == "scatter":
        scenes.pebble_scatter()
        info["objects"] = sorted(obj.name for obj in scene.objects)
    elif kind != "empty":
        raise ValueError("unknown scene kind {!r}".format(kind))
    for obj in scene.objects:
        obj.select_set(False)
    bpy.context.view_layer.objects.active = None
    bpy.context.view_layer.update()
    info["triangles"] = triangle_count()
    _redraw()
    return info


def triangle_count(names=None):
    """Triangles of the visible mesh objects (or of ``names``), counted by Blender itself."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    total = 0
    for obj in bpy.context.scene.objects:
        if obj.type != "MESH" or obj.get("kdcast_owned") or not obj.visible_get():
            continue
        if names is not None and obj.name not in names:
            continue
        mesh = obj.evaluated_get(depsgraph).data
        mesh.calc_loop_triangles()
        total += len(mesh.loop_triangles)
    return total


def set_view(rotation=(60.0, 0.0, 30.0), location=(0.0, 0.0, 0.5), distance=12.0, lens=50.0):
    """Point the 3D Viewport at ``location`` from Euler ``rotation`` (degrees), in perspective."""
    area = _area()
    space = area.spaces.active
    view = space.region_3d
    view.view_perspective = "PERSP"
    view.view_rotation = Euler([np.radians(a) for a in rotation]).to_quaternion()
    view.view_location = location
    view.view_distance = distance
    space.lens = lens
    area.tag_redraw()


def settings(**values):
    """Set kdcast scene settings (what a person would type into the panel before the test)."""
    target = bpy.context.scene.kdcast
    for name, value in values.items():
        setattr(target, name, value)
    _redraw()
    return {name: _plain(getattr(target, name)) for name in values}


def scene_settings(**values):
    """Set scene properties by dotted path, e.g. {"render.resolution_x": 1280}."""
    scene = bpy.context.scene
    for path, value in values.items():
        owner, _, name = path.rpartition(".")
        setattr(scene.path_resolve(owner) if owner else scene, name, value)
    _redraw()


def shading(**values):
    """Set the 3D Viewport's shading (type, color_type, show_xray, ...)."""
    target = _area().spaces.active.shading
    for name, value in values.items():
        setattr(target, name, value)
    _redraw()


def hide(names, hidden=True):
    for name in names:
        bpy.data.objects[name].hide_set(hidden)
    _redraw()


def select(names, active=None):
    view_layer = bpy.context.view_layer
    for obj in view_layer.objects:
        obj.select_set(obj.name in names)
    view_layer.objects.active = bpy.data.objects[active] if active else None
    _redraw()


def move(name, location):
    bpy.data.objects[name].location = location
    bpy.context.view_layer.update()
    _redraw()


def show_image_editor(area_type="PROPERTIES"):
    """Turn the ``area_type`` area into an Image Editor (undone by reset_scene); its rectangle."""
    screen = _window().screen
    index, area = next((i, a) for i, a in enumerate(screen.areas) if a.type == area_type)
    _original_area_types[index] = area.type
    area.type = "IMAGE_EDITOR"
    area.tag_redraw()
    return index


def fit_image_editor(index):
    """Zoom the Image Editor ``index`` so its whole image shows (for the README's picture)."""
    area = _window().screen.areas[index]
    with bpy.context.temp_override(window=_window(), area=area, region=_region(area)):
        bpy.ops.image.view_all(fit_view=True)
    area.tag_redraw()


def image_editor_view(index):
    """Where the Image Editor ``index`` shows its image: its screen rectangle and zoom."""
    area = _window().screen.areas[index]
    space = area.spaces.active
    region = _region(area)
    image = space.image
    info = dict(image=image.name if image else None, zoom=list(space.zoom),
                region=_screen_rect(region.x, region.y, region.width, region.height))
    if image is not None:
        width, height = image.size
        # view2d maps image UV (0..1) to region pixels.
        x0, y0 = region.view2d.view_to_region(0.0, 0.0, clip=False)
        x1, y1 = region.view2d.view_to_region(1.0, 1.0, clip=False)
        top = _window().height - (region.y + y1)
        info.update(size=[width, height],
                    image_rect=[region.x + x0, int(top), region.x + x1,
                                int(_window().height - (region.y + y0))])
    return info


# --- what the screen should show -------------------------------------------------------------

def _viewport():
    area = _area()
    return area, _region(area), area.spaces.active.region_3d


def project(points):
    """World points -> screen pixels [x, y] (None where a point is behind the view)."""
    _, region, view = _viewport()
    window_height = _window().height
    result = []
    for point in points:
        p = view3d_utils.location_3d_to_region_2d(region, view, Vector(point))
        result.append(None if p is None else
                      [region.x + p.x, window_height - (region.y + p.y)])
    return result


def viewport_rect():
    _, region, _ = _viewport()
    return _screen_rect(region.x, region.y, region.width, region.height)


def ray_under(x, y):
    """What Blender's own ray cast (not kdcast) hits under screen pixel (x, y) of the viewport:
    {"object", "polygon", "location"} or None. kdcast's own overlays are looked through."""
    _, region, view = _viewport()
    coord = (x - region.x, _window().height - y - region.y)
    origin = view3d_utils.region_2d_to_origin_3d(region, view, coord)
    direction = view3d_utils.region_2d_to_vector_3d(region, view, coord)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    scene = bpy.context.scene
    for _ in range(16):
        hit, location, _, polygon, obj, _ = scene.ray_cast(depsgraph, origin, direction)
        if not hit:
            return None
        if not obj.get("kdcast_owned"):
            return dict(object=obj.name, polygon=polygon, location=list(location))
        origin = location + direction * 1e-4
    return None


def polygon_centres(name):
    """World-space centre and normal of every polygon of mesh object ``name``."""
    obj = bpy.data.objects[name]
    matrix = obj.matrix_world
    return [dict(index=p.index, centre=list(matrix @ p.center),
                 normal=list((matrix.to_3x3() @ p.normal).normalized()))
            for p in obj.data.polygons]


def tree_boxes(depths=None):
    """The session tree's node boxes: [[lower xyz, upper xyz, depth], ...] for ``depths``."""
    tree = addon().session.state().tree
    if tree is None:
        return []
    lower, upper, depth = (np.asarray(a) for a in tree.boxes())
    keep = np.ones(len(depth), bool) if depths is None else np.isin(depth, depths)
    return [[lower[i].tolist(), upper[i].tolist(), int(depth[i])] for i in np.flatnonzero(keep)]


def box_objects():
    """The objects in "kdcast Boxes": name, depth, colour, visibility, edge and box counts."""
    coll = bpy.data.collections.get("kdcast Boxes")
    if coll is None:
        return []
    found = []
    for obj in sorted(coll.objects, key=lambda o: o.name):
        loose = np.zeros(len(obj.data.edges), bool)
        obj.data.edges.foreach_get("is_loose", loose)
        found.append(dict(name=obj.name, depth=obj.get("kdcast_depth"), color=list(obj.color),
                          visible=obj.visible_get(), edges=len(loose),
                          loose_edges=int(loose.sum())))
    return found


def objects():
    """Every object: name, type, visibility, selection, owned flag."""
    view_layer = bpy.context.view_layer
    return [dict(name=o.name, type=o.type, visible=o.visible_get(), owned=bool(o.get("kdcast_owned")),
                 selected=o.select_get(), active=view_layer.objects.active == o)
            for o in bpy.context.scene.objects]


def mesh_selection(name):
    """The selected polygons of mesh object ``name``."""
    mesh = bpy.data.objects[name].data
    flags = np.zeros(len(mesh.polygons), bool)
    mesh.polygons.foreach_get("select", flags)
    return np.flatnonzero(flags).tolist()


def _plain(value):
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, set)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return repr(value)


def session():
    """The add-on's session: stats, last pick and collision, preview numbers, progress."""
    state = addon().session.state()
    return _plain(dict(has_tree=state.tree is not None, stats=state.stats,
                       last_pick=state.last_pick, last_collision=state.last_collision,
                       pixels=state.pixels, width=state.width, height=state.height,
                       fps_kdtree=state.fps_kdtree, fps_brute=state.fps_brute,
                       render_progress=state.render_progress,
                       build_progress=getattr(state, "build_progress", None),
                       out_of_date=getattr(state, "out_of_date", None)))


def image(name="kdcast Preview"):
    """An image's size, storage and colour space, or None."""
    found = bpy.data.images.get(name)
    if found is None:
        return None
    return dict(size=list(found.size), is_float=found.is_float,
                colorspace=found.colorspace_settings.name)


def threads():
    """Names of the Python threads alive in Blender (the preview renders on one of its own)."""
    import threading
    return [t.name for t in threading.enumerate()]


def text(name="kdcast Report"):
    """A Text datablock's line count and where its cursor and open Text Editors are."""
    found = bpy.data.texts.get(name)
    if found is None:
        return None
    editors = [dict(top=a.spaces.active.top) for a in _window().screen.areas
               if a.type == "TEXT_EDITOR" and a.spaces.active.text == found]
    return dict(lines=len(found.lines), current_line=found.current_line_index, editors=editors,
                body=found.as_string())


def image_samples(name="kdcast Preview", step=16, uniform=3):
    """Pixels of an image on a grid every ``step`` pixels where the (2*uniform+1)^2 block around
    them is one colour (so screen resampling cannot blur them): [[x, y, r, g, b] bytes],
    y counted from the image's bottom row as Blender stores it."""
    found = bpy.data.images[name]
    width, height = found.size
    pixels = np.empty(width * height * found.channels, np.float32)
    found.pixels.foreach_get(pixels)
    rgb = np.rint(pixels.reshape(height, width, found.channels)[..., :3] * 255).astype(int)
    samples = []
    for y in range(uniform, height - uniform, step):
        for x in range(uniform, width - uniform, step):
            block = rgb[y - uniform:y + uniform + 1, x - uniform:x + uniform + 1]
            if (block == rgb[y, x]).all():
                samples.append([x, y] + rgb[y, x].tolist())
    return samples


def image_rgb(name="kdcast Preview"):
    """An image's pixels as [rows][columns][r, g, b] bytes, bottom row first."""
    found = bpy.data.images[name]
    width, height = found.size
    pixels = np.empty(width * height * found.channels, np.float32)
    found.pixels.foreach_get(pixels)
    return np.rint(pixels.reshape(height, width, found.channels)[..., :3] * 255).astype(int).tolist()


def image_bytes_summary(name="kdcast Preview"):
    """How many pixels of an image are the background (64 grey) and how many are pure white."""
    found = bpy.data.images[name]
    width, height = found.size
    pixels = np.empty(width * height * found.channels, np.float32)
    found.pixels.foreach_get(pixels)
    rgb = np.rint(pixels.reshape(-1, found.channels)[:, :3] * 255).astype(int)
    background = (rgb == 64).all(axis=1)
    white = (rgb == 255).all(axis=1)
    return dict(pixels=int(len(rgb)), background=int(background.sum()),
                white=int((white & ~background).sum()))


def view_eye():
    """Where the 3D Viewport looks from (world space)."""
    _, _, view = _viewport()
    return list(view.view_matrix.inverted().translation)


def run_operator(name, **properties):
    """Run bpy.ops.kdcast.<name> as a script would (EXEC_DEFAULT); its result or error text."""
    try:
        return sorted(getattr(bpy.ops.kdcast, name)(**properties))
    except RuntimeError as exc:
        return ["ERROR", str(exc)]


def overlapping_triangles(query, other):
    """The triangles of ``other`` that intersect ``query``'s, by Blender's own BVH test
    (mathutils.bvhtree, independent of kdcast): {"polygons": sorted polygon indices,
    "centres": world-space centre of each such triangle}."""
    from mathutils.bvhtree import BVHTree
    depsgraph = bpy.context.evaluated_depsgraph_get()

    def triangles(name):
        obj = bpy.data.objects[name].evaluated_get(depsgraph)
        mesh = obj.to_mesh()
        mesh.calc_loop_triangles()
        matrix = obj.matrix_world
        vertices = [matrix @ v.co for v in mesh.vertices]
        found = [(tuple(t.vertices), t.polygon_index) for t in mesh.loop_triangles]
        obj.to_mesh_clear()
        return vertices, found

    query_vertices, query_triangles = triangles(query)
    other_vertices, other_triangles = triangles(other)
    query_tree = BVHTree.FromPolygons(query_vertices, [t for t, _ in query_triangles])
    other_tree = BVHTree.FromPolygons(other_vertices, [t for t, _ in other_triangles])
    hit = sorted({j for _, j in query_tree.overlap(other_tree)})
    return dict(polygons=sorted({other_triangles[j][1] for j in hit}),
                centres=[list(sum((other_vertices[i] for i in other_triangles[j][0]), Vector()) / 3)
                         for j in hit])


def polygon_triangle_centres(name, polygons):
    """World-space centres of the triangles of ``polygons`` of mesh object ``name``."""
    obj = bpy.data.objects[name]
    mesh = obj.data
    mesh.calc_loop_triangles()
    matrix = obj.matrix_world
    wanted = set(polygons)
    return [list(matrix @ (sum((mesh.vertices[i].co for i in t.vertices), Vector()) / 3))
            for t in mesh.loop_triangles if t.polygon_index in wanted]


def info_reports():
    """Every report the window has shown, from the Info editor's log, oldest first (messages,
    and the Python command of each operator run; the editor's copy leaves out their kind).

    Blender prints a finished operator's reports to its console, but not the warning of one
    that was cancelled: the Info editor keeps them all. The Timeline at the window's bottom
    becomes an Info editor the first time (and stays one: switching back and forth redraws).
    """
    window = _window()
    area = next((a for a in window.screen.areas if a.type == "INFO"), None)
    if area is None:
        area = next(a for a in window.screen.areas if a.type == "DOPESHEET_EDITOR")
        area.type = "INFO"
    wm = bpy.context.window_manager
    clipboard_before = wm.clipboard
    try:
        wm.clipboard = ""
        with bpy.context.temp_override(window=window, area=area, region=_region(area)):
            bpy.ops.info.select_all(action="SELECT")
            bpy.ops.info.report_copy()
            bpy.ops.info.select_all(action="DESELECT")
        return [line for line in wm.clipboard.splitlines() if line.strip()]
    finally:
        wm.clipboard = clipboard_before


def kdtree_panels():
    """The registered panel classes of the sidebar's Kd-tree tab: parents before children."""
    panels = []
    for name in dir(bpy.types):
        cls = getattr(bpy.types, name, None)
        if isinstance(cls, type) and issubclass(cls, bpy.types.Panel) \
                and getattr(cls, "bl_space_type", None) == "VIEW_3D" \
                and getattr(cls, "bl_category", None) == "Kd-tree":
            panels.append(cls)
    return sorted(panels, key=lambda cls: bool(getattr(cls, "bl_parent_id", "")))


def panel_items():
    """What the kdcast panels of the 3D Viewport's sidebar draw now, main panel first."""
    from recording_layout import draw_panel  # tests/blender/recording_layout.py
    log = []
    for cls in kdtree_panels():
        if not hasattr(cls, "poll") or cls.poll(bpy.context):
            draw_panel(cls, log)
    for entry in log:  # plain JSON for the channel
        entry.pop("properties", None)
    return log


def setting_properties():
    """Every kdcast scene setting: identifier, name, type, description, animatable, ranges,
    enum items (identifier, name, description)."""
    found = []
    for prop in bpy.types.Scene.bl_rna.properties["kdcast"].fixed_type.properties:
        if prop.identifier in {"rna_type", "name"}:
            continue
        entry = dict(identifier=prop.identifier, name=prop.name, type=prop.type,
                     description=prop.description, animatable=prop.is_animatable)
        if prop.type in {"INT", "FLOAT"} and not prop.is_array:
            entry.update(hard_min=prop.hard_min, hard_max=prop.hard_max)
        if prop.type == "ENUM":
            entry["items"] = [[i.identifier, i.name, i.description] for i in prop.enum_items]
        found.append(entry)
    return found


def operator_descriptions():
    """{bl_idname: description} of the kdcast operators."""
    return {cls.bl_idname: (cls.__doc__ or "").strip() for cls in bpy.types.Operator.__subclasses__()
            if getattr(cls, "bl_idname", "").startswith("kdcast.")}


def preset(name):
    """kdcast.preset(name) from the add-on's native module."""
    return _plain(addon().native.load().preset(name))


def forget_tree():
    """Drop the session's tree (what a change in the scene should do), keeping the scene."""
    addon().session.reset()
    _redraw()


def show_text_editor(area_type="PROPERTIES", name="kdcast Report"):
    """Turn the ``area_type`` area into a Text Editor (undone by reset_scene) showing ``name``
    once it exists (the editor follows the Text when the add-on writes it)."""
    index = show_image_editor(area_type)
    area = _window().screen.areas[index]
    area.type = "TEXT_EDITOR"
    area.spaces.active.text = bpy.data.texts.get(name) or bpy.data.texts.new(name)
    area.tag_redraw()
    return index


def build_at_setting_extremes(names):
    """For each setting in ``names``, at its lowest and highest value the panel allows, what
    Build Tree (run as a script would) says: ["name=value: error", ...] for those refused."""
    settings = bpy.context.scene.kdcast
    refused = []
    for name in names:
        prop = settings.bl_rna.properties[name]
        for value in (prop.hard_min, prop.hard_max):
            settings.property_unset(name)
            setattr(settings, name, value)
            addon().session.reset()
            result = run_operator("build_tree")
            if result[0] == "ERROR":
                refused.append("{}={}: {}".format(name, value, result[1].strip()))
        settings.property_unset(name)
    return refused


def panel_texts():
    """The texts of the labels the Kd-tree panels draw now (what a person reads there)."""
    return [item["text"] for item in panel_items() if item["kind"] in {"label", "progress"}]


def overlays():
    """Names of kdcast's highlight overlays in the scene."""
    return sorted(o.name for o in bpy.context.scene.objects
                  if o.get("kdcast_owned") and o.name.startswith("kdcast ")
                  and o.users_collection and o.users_collection[0].name == "kdcast Highlights")


def pick_with_ray(origin, direction):
    """Select Triangle as a script calls it (a ray, no click): for checks of what a pick shows."""
    return run_operator("select_triangle", origin=origin, direction=direction)
