"""What every kdcast operator shares: turning failures into error reports, and redraws."""

import traceback

from .. import native
from ..errors import UserError


def reported(operator, function, *args):
    """Run ``function``; any failure becomes ``self.report({'ERROR'}, ...)`` + {'CANCELLED'}."""
    try:
        return function(*args)
    except (UserError, native.NativeUnavailable) as exc:
        operator.report({"ERROR"}, str(exc))
    except (ValueError, TypeError) as exc:  # kdcast's input validation, the exporter's checks
        operator.report({"ERROR"}, str(exc))
    except Exception as exc:  # a bug: keep Blender running and leave the trace in the console
        traceback.print_exc()
        operator.report({"ERROR"}, "kdcast failed: {}: {}".format(type(exc).__name__, exc))
    return {"CANCELLED"}


def redraw_areas(context, *types):
    screen = getattr(context, "screen", None)
    if screen is None:
        return
    for area in screen.areas:
        if not types or area.type in types:
            area.tag_redraw()
