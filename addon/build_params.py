"""The add-on's settings as kdcast arguments, and kdcast.DEFAULTS as the settings' ranges (no bpy).

``settings`` is ``scene.kdcast`` (props.KDCAST_PG_settings) or anything with its attributes;
``kdcast`` is the native module (``native.load()``). kdcast spells "automatic" as None (see
kdcast.DEFAULTS); a Blender property cannot hold None, so Threads and Max Depth each have a mode
beside the number: AUTO passes None, FIXED passes the number. This module is the one place that
translates between the two.
"""

AUTO, FIXED = "AUTO", "FIXED"

# The settings a preset writes (kdcast.preset(name) -> these), in the panel's order.
PRESET_SETTINGS = ("traversal_cost", "intersection_cost", "empty_bonus", "max_depth_mode",
                   "max_depth", "clip", "leaf_size", "intersector", "shadow_offset",
                   "resolution_scale")


def threads(settings):
    """kdcast's threads argument: None (all cores) or the fixed count."""
    return settings.threads if settings.threads_mode == FIXED else None


def max_depth(settings):
    """kdcast's max_depth argument: None (automatic) or the fixed depth."""
    return settings.max_depth if settings.max_depth_mode == FIXED else None


def set_threads(settings, count):
    """Write kdcast's threads value (None: all cores) into the settings."""
    if count is None:
        settings.threads_mode = AUTO
    else:
        settings.threads, settings.threads_mode = count, FIXED


def thread_total(kdcast, count):
    """How many threads kdcast runs for the threads argument ``count`` (None: all cores)."""
    return kdcast.hardware_threads() if count is None else count


def kdtree_arguments(settings):
    """kdcast.KdTree keyword arguments from the settings."""
    return dict(traversal_cost=settings.traversal_cost,
                intersection_cost=settings.intersection_cost,
                empty_bonus=settings.empty_bonus, max_depth=max_depth(settings),
                clip=settings.clip, leaf_size=settings.leaf_size, threads=threads(settings))


def tree_key(settings):
    """The KdTree arguments that shape the tree (the thread count never changes it)."""
    arguments = kdtree_arguments(settings)
    del arguments["threads"]
    return arguments


def preset_settings(kdcast, name):
    """{setting: value} that kdcast.preset(name) ('draft', ...) gives the add-on's settings.

    A preset with an automatic depth sets Max Depth's mode to AUTO and leaves its number alone.
    """
    preset = kdcast.preset(name)
    build, render = preset["build"], preset["render"]
    values = dict(traversal_cost=build["traversal_cost"],
                  intersection_cost=build["intersection_cost"], empty_bonus=build["empty_bonus"],
                  max_depth_mode=AUTO if build["max_depth"] is None else FIXED,
                  max_depth=build["max_depth"], clip=build["clip"], leaf_size=build["leaf_size"],
                  intersector=render["intersector"].upper(),
                  shadow_offset=render["shadow_offset"].upper(),
                  resolution_scale=preset["resolution_scale"])
    return {key: values[key] for key in PRESET_SETTINGS if values[key] is not None}


# ----------------------------------------------------------------------------------------------
# kdcast.DEFAULTS -> property arguments

def number_options(kdcast, name, default=None, precision=None):
    """{'default', 'min', 'max'} of the property for kdcast.DEFAULTS[name]: its range is exactly
    the one kdcast accepts. ``default`` stands in where kdcast's is None (automatic, required).
    A float shown with ``precision`` decimals cannot show a positive minimum below 10^-precision
    (kdcast's "greater than 0" is 1e-45, which the panel would show as 0.00): its minimum is
    raised to the smallest value the panel shows as what it is, still one kdcast accepts.
    Without the native module only ``default`` is known (the panel then shows why)."""
    if kdcast is None:
        return {} if default is None else dict(default=default)
    setting = kdcast.DEFAULTS[name]
    minimum = setting.minimum
    if precision is not None:
        minimum = max(minimum, 10.0 ** -precision)
    options = dict(default=setting.default if setting.default is not None else default,
                   min=minimum, max=setting.maximum)
    if precision is not None:
        options["precision"] = precision
    return {key: value for key, value in options.items() if value is not None}


def description_of(kdcast, name):
    """The tooltip of the setting for kdcast.DEFAULTS[name]: its doc, sentence-cased (one text
    for the Python API and the panel). Empty without the native module."""
    if kdcast is None:
        return ""
    doc = kdcast.DEFAULTS[name].doc
    return doc[:1].upper() + doc[1:]


def fixed_start(kdcast, name):
    """The number a Fixed mode starts at: every core for threads, the deepest level for max_depth
    (only the SAH then ends the tree). None without the native module."""
    if kdcast is None:
        return None
    return kdcast.hardware_threads() if name == "threads" else kdcast.DEFAULTS[name].maximum


def default_of(kdcast, name, fallback):
    """kdcast.DEFAULTS[name].default (a flag or a choice), or ``fallback`` without kdcast."""
    return fallback if kdcast is None else kdcast.DEFAULTS[name].default


def choice_items(kdcast, name, texts):
    """EnumProperty items for the choice kdcast.DEFAULTS[name]: kdcast's names upper-cased,
    labelled from ``texts`` ({name: (label, description)}), in kdcast's order."""
    names = kdcast.DEFAULTS[name].choices if kdcast is not None else tuple(texts)
    return tuple((choice.upper(), *texts[choice]) for choice in names)
