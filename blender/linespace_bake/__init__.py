"""linespace for Blender: bake exact ambient occlusion, and the soft shadows of the scene's
polygonal area lights, into a colour attribute or an image texture of the selected objects.

The values are linespace's exact ones (no samples, no noise, the same on every run): per
vertex, the angle-weighted mean over the faces around the vertex of the limit from each face;
per texel, the value at the texel centre's point of its triangle, padded past the UV islands
by ``margin`` pixels. Every visible mesh object occludes (with its modifiers applied).

From the UI: 3D Viewport > Sidebar > linespace. From Python (headless, ``bpy``)::

    bpy.ops.object.linespace_bake(mode="AO", target="COLOR_ATTRIBUTE", distance=0.5)

or ``linespace_bake.core.bake(context, objects, ...)`` for the values themselves.
"""

bl_info = {
    "name": "linespace: exact AO and soft shadow bake",
    "author": "linespace developers",
    "version": (0, 1, 0),
    "blender": (4, 2, 0),
    "location": "3D Viewport > Sidebar > linespace",
    "description": "Bake exact, noise-free ambient occlusion and area-light shadows",
    "category": "Render",
}

import bpy

from . import core

MODES = [
    ("AO", "Ambient Occlusion", "Occlusion within the distance (as Cycles' AO bake)"),
    ("SHADOWS", "Area Light Shadows", "Irradiance from the scene's square and rectangle area lights, with their exact soft shadows"),
]
TARGETS = [
    ("COLOR_ATTRIBUTE", "Color Attribute", "A float colour attribute per vertex"),
    ("IMAGE", "Image Texture", "A float image in the objects' active UV map"),
]
WEIGHTINGS = [
    ("COSINE", "Cosine", "Directions weighted by the cosine to the normal (Cycles' AO)"),
    ("UNIFORM", "Uniform", "The fraction of hemisphere directions (libigl, MeshLab)"),
]
OUTPUTS = [
    ("ACCESSIBILITY", "Accessibility", "1 - occlusion: white where open (Blender's AO bake)"),
    ("OCCLUSION", "Occlusion", "White where occluded"),
]


def _props(cls):
    """The bake settings, shared by the operator and the scene's panel settings."""
    cls.__annotations__ = {
        "mode": bpy.props.EnumProperty(name="Mode", items=MODES, default="AO"),
        "target": bpy.props.EnumProperty(name="Target", items=TARGETS, default="COLOR_ATTRIBUTE"),
        "distance": bpy.props.FloatProperty(name="Distance", description="Occluders beyond this distance do not count (AO)", default=1.0, min=1e-6, soft_max=100.0, unit="LENGTH"),
        "weighting": bpy.props.EnumProperty(name="Weighting", items=WEIGHTINGS, default="COSINE"),
        "falloff": bpy.props.BoolProperty(name="Falloff", description="Weight occluders by (1 - distance / Distance)", default=False),
        "output": bpy.props.EnumProperty(name="Output", items=OUTPUTS, default="ACCESSIBILITY"),
        "name": bpy.props.StringProperty(name="Name", description="Colour attribute or image to write", default="linespace_AO"),
        "resolution": bpy.props.IntProperty(name="Resolution", description="Image size in pixels (square)", default=1024, min=8, max=16384),
        "margin": bpy.props.IntProperty(name="Margin", description="Pixels filled past the UV islands", default=16, min=0, max=256),
        "filepath": bpy.props.StringProperty(name="Save To", description="Also save the image (OpenEXR) here", default="", subtype="FILE_PATH"),
        "threads": bpy.props.IntProperty(name="Threads", description="0: all cores", default=0, min=0),
        "weld_distance": bpy.props.FloatProperty(name="Weld Distance", description="Vertices (of any objects) closer than this are merged before baking, so that objects modelled to touch do touch (single-precision transforms leave slits that light leaks through); 0 disables", default=1e-5, min=0.0, soft_max=1e-2, precision=6, unit="LENGTH"),
    }
    return cls


@_props
class LinespaceBakeSettings(bpy.types.PropertyGroup):
    pass


def _settings(src):
    return {k: getattr(src, k) for k in ("mode", "target", "distance", "weighting", "falloff", "output", "name", "resolution", "margin", "filepath", "threads", "weld_distance")}


@_props
class OBJECT_OT_linespace_bake(bpy.types.Operator):
    """Bake exact ambient occlusion or area-light shadows into the selected objects"""

    bl_idname = "object.linespace_bake"
    bl_label = "Bake (linespace)"
    bl_options = {"REGISTER"}

    def execute(self, context):
        objects = [o for o in context.selected_objects if o.type == "MESH"]
        wm = context.window_manager
        wm.progress_begin(0, 1)
        try:
            report = core.bake(context, objects, **_settings(self))
        except core.BakeError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        for w in report["warnings"]:
            self.report({"WARNING"}, w)
        self.report({"INFO"}, report["summary"])
        return {"FINISHED"}


class VIEW3D_PT_linespace_bake(bpy.types.Panel):
    bl_label = "linespace Bake"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "linespace"

    def draw(self, context):
        s = context.scene.linespace_bake
        col = self.layout.column()
        col.prop(s, "mode")
        if s.mode == "AO":
            col.prop(s, "distance")
            col.prop(s, "weighting")
            col.prop(s, "falloff")
            col.prop(s, "output")
        col.prop(s, "target")
        col.prop(s, "name")
        if s.target == "IMAGE":
            col.prop(s, "resolution")
            col.prop(s, "margin")
            col.prop(s, "filepath")
        col.prop(s, "weld_distance")
        col.prop(s, "threads")
        op = col.operator(OBJECT_OT_linespace_bake.bl_idname)
        for k, v in _settings(s).items():
            setattr(op, k, v)


CLASSES = (LinespaceBakeSettings, OBJECT_OT_linespace_bake, VIEW3D_PT_linespace_bake)


def register():
    for c in CLASSES:
        bpy.utils.register_class(c)
    bpy.types.Scene.linespace_bake = bpy.props.PointerProperty(type=LinespaceBakeSettings)


def unregister():
    del bpy.types.Scene.linespace_bake
    for c in reversed(CLASSES):
        bpy.utils.unregister_class(c)
