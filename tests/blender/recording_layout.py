"""A stand-in for bpy.types.UILayout that records what a panel's draw() would show.

Used wherever a test reads a panel without a screen: the tests of this folder (inside Blender and
with the bpy wheels), tests/headless/cost_panel_in_blender.py (blender -b) and the window suite's
in-Blender side (tests/ui/in_blender.py).

Each entry of the log is a dict: kind ("label", "prop", "operator", "progress", or the name of any
other layout call), its text as Blender would show it (a prop's name or an operator's label unless
``text=`` overrides it), name (the property or operator), icon, the panel, whether
``use_property_split`` was on, whether it is drawn active (not greyed out: ``layout.active`` of it
and every layout around it), and for an operator the properties the panel set on it. A prop must
exist on its data and a kdcast operator must be registered: a panel that names a missing one fails
here as it would fail in Blender.
"""

import bpy


class OperatorProperties:
    """What ``layout.operator()`` returns: keeps the attributes the panel sets (e.g. ``topic``)."""


def draw_panel(cls, log, context=None):
    """Record ``cls``'s draw_header() and draw() into ``log``, as Blender would call them."""
    context = bpy.context if context is None else context
    for method in ("draw_header", "draw"):
        if hasattr(cls, method):
            stand_in = type("PanelStandIn", (), {"__getattr__": lambda self, n, c=cls: getattr(c, n)})()
            stand_in.layout = RecordingLayout(log, cls.bl_label)
            getattr(cls, method)(stand_in, context)
    return log


class RecordingLayout:
    def __init__(self, log, panel=None, split=False, parent=None):
        self._log, self._panel, self._parent = log, panel, parent
        self.use_property_split = split
        self.use_property_decorate = True
        self.alignment = "EXPAND"
        self.enabled = self.active = True

    def _child(self, *args, **kwargs):
        return RecordingLayout(self._log, self._panel, self.use_property_split, parent=self)

    def _drawn_active(self):
        return self.active and (self._parent is None or self._parent._drawn_active())

    row = column = box = split = grid_flow = column_flow = _child

    def _record(self, kind, text, name=None, **extra):
        entry = dict(kind=kind, text=text, name=name, panel=self._panel,
                     split=bool(self.use_property_split), active=bool(self._drawn_active()),
                     **extra)
        self._log.append(entry)
        return entry

    def label(self, text="", icon="NONE", **kwargs):
        self._record("label", text, icon=icon)

    def prop(self, data, name, text=None, icon="NONE", **kwargs):
        prop = data.bl_rna.properties.get(name)
        assert prop is not None, "the panel shows a property {} that {} has not".format(
            name, type(data).__name__)
        self._record("prop", prop.name if text is None else text, name, icon=icon, type=prop.type,
                     toggle=bool(kwargs.get("toggle")) or kwargs.get("expand", False))

    def operator(self, idname, text=None, icon="NONE", **kwargs):
        module, name = idname.split(".")
        op_class = getattr(bpy.types, "{}_OT_{}".format(module.upper(), name), None)
        assert op_class is not None or module != "kdcast", \
            "the panel shows an operator {} that is not registered".format(idname)
        label = op_class.bl_label if op_class is not None else idname
        properties = OperatorProperties()
        self._record("operator", label if text is None else text, idname, icon=icon,
                     properties=properties)
        return properties

    def progress(self, factor=0.0, text="", **kwargs):
        self._record("progress", text, factor=factor)

    def __getattr__(self, name):  # separator(), template_*(), ...: recorded by name
        def call(*args, **kwargs):
            self._record(name, kwargs.get("text", ""))
            return self._child()
        return call
