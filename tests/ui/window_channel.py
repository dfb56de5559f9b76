"""Inside the windowed Blender: answer the test's requests from a bpy.app.timers callback.

    blender --python tests/ui/window_channel.py      (KDCAST_UI_CHANNEL=<folder> in the environment)

The test writes ``<n>.request.json`` ({"function", "args", "kwargs"}) into the folder; this timer,
which runs on Blender's main thread between events, calls ``in_blender.<function>`` and writes
``<n>.reply.json`` ({"value"} or {"error"}). Because timers only run while Blender's event loop
does, a request that goes unanswered is itself a finding: the window is frozen.

The channel inspects and prepares; the actions under test are real clicks and keys.
"""

import json
import os
import sys
import traceback

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)

import in_blender  # noqa: E402

FOLDER = os.environ["KDCAST_UI_CHANNEL"]
POLL_SECONDS = 0.02


def _answer(name):
    path = os.path.join(FOLDER, name)
    with open(path) as handle:
        request = json.load(handle)
    os.remove(path)
    try:
        function = getattr(in_blender, request["function"])
        reply = {"value": function(*request.get("args", ()), **request.get("kwargs", {}))}
    except Exception:
        reply = {"error": traceback.format_exc()}
    reply_path = os.path.join(FOLDER, name.replace(".request.json", ".reply.json"))
    with open(reply_path + ".tmp", "w") as handle:
        json.dump(reply, handle)
    os.replace(reply_path + ".tmp", reply_path)  # the test never reads half a reply


def _poll():
    for name in sorted(os.listdir(FOLDER)):
        if name.endswith(".request.json"):
            _answer(name)
    return POLL_SECONDS


bpy.app.timers.register(_poll, first_interval=0.5, persistent=True)
