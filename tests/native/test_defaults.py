"""kdcast.DEFAULTS: every setting's default and range are the ones kdcast itself uses and checks.

Each bound is accepted by the real call and the value just past it is refused; the defaults are
the arguments' defaults (the bindings read SweepConfig and RenderSettings, as DEFAULTS does); the
presets start from them; Setting.accepts says what the call says.
"""
import ast
import math
import re

import numpy as np
import pytest

import kdcast

import geometry
from test_leaf_size import tree_digest
from test_render import camera

V, F = geometry.subdivided_cube(2)
ORIGINS = np.array([[0.5, 0.5, 3.0], [0.2, 0.3, -2.0]])
DIRECTIONS = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])


def build(name, value):
    return kdcast.KdTree(V, F, **{name: value})


def render(name=None, value=None, width=8, height=6, **arguments):
    if name is not None:
        arguments[name] = value
        if name in ("width", "height"):  # the other side 1: the largest image stays small
            arguments.setdefault("height" if name == "width" else "width", 1)
    width, height = arguments.pop("width", width), arguments.pop("height", height)
    view_inverse, projection_inverse = camera((0.5, -3.0, 0.5), (0.5, 0.5, 0.5), 8, 6)
    return kdcast.render(kdcast.Scene(V, F), kdcast.KdTree(V, F), view_inverse, projection_inverse,
                         width, height, (2.0, -3.0, 4.0), **arguments)


def query(name, value):
    return kdcast.KdTree(V, F).intersect(ORIGINS, DIRECTIONS, **{name: value})


def collide(name, value):
    return kdcast.collide(kdcast.KdTree(V, F), V, F, **{name: value})


# Each setting with the calls that take it.
CALLS = {
    "traversal_cost": [build], "intersection_cost": [build], "empty_bonus": [build],
    "max_depth": [build], "clip": [build], "leaf_size": [build], "max_duplication": [build],
    "algorithm": [build], "threads": [build, query, render, collide],
    "intersector": [query, render], "shading": [render], "shadows": [render],
    "smooth_normals": [render], "shadow_offset": [render], "cost": [render], "width": [render], "height": [render],
    "resolution_scale": [lambda name, value: kdcast.scaled_size(64, 48, value)],
}


def past(setting, bound, direction):
    """The first value beyond ``bound`` (float32 for float settings)."""
    if isinstance(bound, int):
        return bound + direction
    with np.errstate(over="ignore"):  # past the largest float32 is inf
        return float(np.nextafter(np.float32(bound), np.float32(direction * np.inf)))


def test_every_setting_is_listed_and_documented():
    assert set(kdcast.DEFAULTS) == set(CALLS)
    for name, setting in kdcast.DEFAULTS.items():
        assert setting.name == name and setting.doc
        assert (setting.default is None) == (name in ("threads", "max_depth", "width", "height"))
        assert bool(setting.automatic) == (name in ("threads", "max_depth"))
        assert setting.default is None or setting.accepts(setting.default)


NUMBERS = [name for name, s in kdcast.DEFAULTS.items() if s.minimum is not None]


@pytest.mark.parametrize("name", NUMBERS)
def test_each_bound_is_accepted_and_just_past_it_is_refused(name):
    setting = kdcast.DEFAULTS[name]
    inside = [setting.minimum] + ([setting.maximum] if math.isfinite(setting.maximum) else [])
    outside = [past(setting, setting.minimum, -1)]
    if math.isfinite(setting.maximum):
        outside.append(past(setting, setting.maximum, +1))
    for call in CALLS[name]:
        for value in inside:
            call(name, value)
        for value in outside:
            with pytest.raises(ValueError, match=name):
                call(name, value)
    assert all(setting.accepts(v) for v in inside)
    assert not any(setting.accepts(v) for v in outside)


@pytest.mark.parametrize("name", [n for n, s in kdcast.DEFAULTS.items() if s.choices])
def test_each_choice_is_accepted_and_another_refused(name):
    setting = kdcast.DEFAULTS[name]
    assert setting.default in setting.choices
    for call in CALLS[name]:
        for choice in setting.choices:
            call(name, choice)
        with pytest.raises(ValueError, match=name):
            call(name, "no-such-" + name)
    assert not setting.accepts("no-such-" + name) and not setting.accepts(3)


def test_automatic_is_none_and_a_number_means_itself():
    assert kdcast.DEFAULTS["threads"].accepts(None) and kdcast.DEFAULTS["max_depth"].accepts(None)
    assert not kdcast.DEFAULTS["traversal_cost"].accepts(None)
    tree = kdcast.KdTree(V, F, max_depth=0)
    assert tree.stats["nodes"] == 1  # depth 0: the root is a leaf, not "automatic"
    automatic = kdcast.KdTree(V, F, max_depth=None)
    limit = kdcast.KdTree.default_max_depth(len(F))
    assert tree_digest(automatic) == tree_digest(kdcast.KdTree(V, F, max_depth=limit))
    for bad in (0, -1):
        with pytest.raises(ValueError, match="threads"):
            kdcast.KdTree(V, F, threads=bad)


def signature_defaults(function):
    """{argument: default} from a pybind11 function's signature line."""
    line = function.__doc__.strip().splitlines()[0]
    return {name: ast.literal_eval(value) for name, value in
            re.findall(r"(\w+): [^=,()]*(?:\([^)]*\))?[^=,]* = ('[^']*'|[-\w.+]+)", line)}


@pytest.mark.parametrize("function", [kdcast.KdTree.__init__, kdcast.render, kdcast.sweep_trace,
                                      kdcast.KdTree.intersect, kdcast.KdTree.occluded,
                                      kdcast.BruteForce.intersect])
def test_argument_defaults_are_the_defaults(function):
    defaults = signature_defaults(function)
    shared = set(defaults) & set(kdcast.DEFAULTS)
    assert shared, defaults
    for name in shared:
        assert defaults[name] == kdcast.DEFAULTS[name].default, name


def test_the_defaults_build_and_render_what_no_arguments_do():
    mesh = geometry.goal_scene(2000)
    build_defaults = {name: kdcast.DEFAULTS[name].default for name in
                      ("traversal_cost", "intersection_cost", "empty_bonus", "max_depth", "clip",
                       "leaf_size", "max_duplication", "algorithm", "threads")}
    assert tree_digest(kdcast.KdTree(*mesh, **build_defaults)) == tree_digest(kdcast.KdTree(*mesh))
    render_defaults = {name: kdcast.DEFAULTS[name].default for name in
                       ("shading", "shadows", "smooth_normals", "intersector", "shadow_offset",
                        "threads")}
    np.testing.assert_array_equal(render()[0], render(**render_defaults)[0])


def test_the_balanced_preset_is_the_defaults():
    build = kdcast.preset("balanced")["build"]
    assert build == {name: kdcast.DEFAULTS[name].default for name in build}
    assert kdcast.preset("balanced")["render"] == {
        "intersector": kdcast.DEFAULTS["intersector"].default,
        "shadow_offset": kdcast.DEFAULTS["shadow_offset"].default}
    assert kdcast.preset("balanced")["resolution_scale"] == kdcast.DEFAULTS["resolution_scale"].default


def test_defaults_cannot_be_changed_by_accident():
    with pytest.raises(TypeError):
        kdcast.DEFAULTS["traversal_cost"] = None
    with pytest.raises(AttributeError):
        kdcast.DEFAULTS["traversal_cost"].default = 1.0
