"""The Cost View panel's numbers as buttons: hovering one shows what it means, clicking puts the
explanation in the Info line (Blender labels have no tooltips)."""

import bpy
from bpy.props import StringProperty

from .. import cost_view


class KDCAST_OT_explain_cost(bpy.types.Operator):
    """What this number of the Cost View means"""
    bl_idname = "kdcast.explain_cost"
    bl_label = "Explain Cost"
    bl_options = {"INTERNAL"}

    topic: StringProperty(name="Topic", description="Which number: " + ", ".join(cost_view.EXPLANATIONS))

    @classmethod
    def description(cls, context, properties):
        return cost_view.EXPLANATIONS.get(properties.topic, cls.__doc__)

    def execute(self, context):
        self.report({"INFO"}, cost_view.EXPLANATIONS.get(self.topic, self.__doc__))
        return {"FINISHED"}


CLASSES = (KDCAST_OT_explain_cost,)
