"""The add-on's work, without UI: gather the scene's geometry and lights into linespace,
bake, and write colour attributes or images. Usable from scripts: ``core.bake(...)``.

Conventions between the two programs:

- Geometry: every visible mesh object, evaluated (modifiers applied), in world space;
  triangles from Blender's loop triangles, their normal the face's (Blender's winding is
  linespace's: the normal is ``(v1 - v0) x (v2 - v0)``); a mirroring transform keeps it.
- Welding: Blender stores coordinates in single precision, and transforms too, so objects
  modelled to touch (the walls and floor of a room made of separate planes) miss each other by
  ~1e-7 of their size: exactly, light leaks through such slits, and it shows at the vertices
  where they meet. Before baking, vertices (of all objects) closer than ``weld`` (default 1e-5,
  scene units; Blender's "Merge by Distance" idea, positions only) are moved onto one of them.
- UVs: Blender's origin is the image's bottom-left, linespace's the top-left: ``v -> 1 - v``,
  and image rows are flipped on the way back.
- Area lights: Square and Rectangle shapes are polygons ``(±x/2, ±y/2, 0)`` emitting along
  the light's local -Z, one-sided, uniformly (a Lambertian emitter) with radiance
  ``Power / (pi * area)`` (so that it emits its Power); the light's colour is not used.
  Disk and Ellipse lights are not polygons: an error names them. Point, spot and sun lights
  are not area lights: skipped, with a warning.
"""

from __future__ import annotations

import math

import numpy as np


class BakeError(Exception):
    """A bake that cannot run (the message says why, naming the object or light)."""


def _linespace():
    try:
        import linespace
    except ImportError as e:
        raise BakeError("the linespace Python package is not installed for Blender's Python (install the extension built with its wheel)") from e
    return linespace


def gather(depsgraph, objects, targets, need_uv):
    """World-space arrays of the mesh `objects` (evaluated): vertices (V, 3), faces (F, 3),
    per-corner UVs (F, 3, 2, top-left; NaN outside the targets or when not `need_uv`), and per
    target its vertex and triangle ranges."""
    verts, faces, uvs = [], [], []
    ranges = {}
    nv = nt = 0
    target_names = {o.name for o in targets}
    for obj in objects:
        ev = obj.evaluated_get(depsgraph)
        me = ev.to_mesh()
        try:
            me.calc_loop_triangles()
            n = len(me.vertices)
            co = np.empty(n * 3, np.float64)
            me.vertices.foreach_get("co", co)
            m = np.array(ev.matrix_world, np.float64)
            co = co.reshape(n, 3) @ m[:3, :3].T + m[:3, 3]
            k = len(me.loop_triangles)
            tv = np.empty(k * 3, np.int64)
            me.loop_triangles.foreach_get("vertices", tv)
            tv = tv.reshape(k, 3)
            uv = np.full((k, 3, 2), np.nan, np.float32)
            if obj.name in target_names:
                if len(me.vertices) != len(obj.data.vertices) and not need_uv:
                    raise BakeError(f"object '{obj.name}': its modifiers change its vertices ({len(obj.data.vertices)} -> {len(me.vertices)}); apply them before baking to a colour attribute")
                if need_uv:
                    layer = me.uv_layers.active
                    if layer is None or obj.data.uv_layers.active is None:
                        raise BakeError(f"object '{obj.name}' has no UV map: add one (UV > Smart UV Project or Lightmap Pack) to bake an image")
                    tl = np.empty(k * 3, np.int64)
                    me.loop_triangles.foreach_get("loops", tl)
                    luv = np.empty(len(me.loops) * 2, np.float32)
                    layer.uv.foreach_get("vector", luv)
                    luv = luv.reshape(-1, 2)
                    uv = luv[tl].reshape(k, 3, 2).copy()
                    uv[..., 1] = 1.0 - uv[..., 1]
                ranges[obj.name] = (nv, n, nt, k)
            if np.linalg.det(m[:3, :3]) < 0:
                tv = tv[:, [0, 2, 1]]
                uv = uv[:, [0, 2, 1]]
            verts.append(co)
            faces.append(tv + nv)
            uvs.append(uv)
            nv += n
            nt += k
        finally:
            ev.to_mesh_clear()
    if nt == 0:
        raise BakeError("the scene has no triangles")
    return np.concatenate(verts), np.concatenate(faces), np.concatenate(uvs), ranges


def weld(vertices, distance):
    """Positions with every cluster of vertices closer than `distance` (per axis, chained) moved
    onto its first vertex; and how many moved. Eight staggered grids of cells `2 * distance`
    wide: two vertices within `distance` of each other on every axis share a cell in one."""
    n = len(vertices)
    if distance <= 0 or n == 0:
        return vertices, 0
    cell = 2.0 * distance
    lab = np.arange(n)
    shifts = [np.array([i & 1, (i >> 1) & 1, (i >> 2) & 1]) * 0.5 for i in range(8)]
    keys = [np.unique(np.floor(vertices / cell + sh).astype(np.int64), axis=0, return_inverse=True)[1].ravel() for sh in shifts]
    for _ in range(16):
        before = lab.copy()
        for inv in keys:
            m = np.full(inv.max() + 1, n)
            np.minimum.at(m, inv, lab)
            lab = m[inv]
        if np.array_equal(lab, before):
            break
    moved = int((lab != np.arange(n)).sum())
    return vertices[lab], moved


def area_lights(depsgraph, scene_objects):
    """The polygonal area lights as linespace lights, and warnings for the lights skipped."""
    lights, warnings = [], []
    for obj in scene_objects:
        if obj.type != "LIGHT":
            continue
        light = obj.data
        if light.type != "AREA":
            warnings.append(f"light '{obj.name}' is a {light.type.lower()} light, not an area light: skipped")
            continue
        if light.shape not in ("SQUARE", "RECTANGLE"):
            raise BakeError(f"area light '{obj.name}' is a {light.shape.lower()}: linespace needs polygonal lights (Square or Rectangle shape)")
        sx = light.size
        sy = light.size if light.shape == "SQUARE" else light.size_y
        local = np.array([[-sx / 2, -sy / 2, 0], [-sx / 2, sy / 2, 0], [sx / 2, sy / 2, 0], [sx / 2, -sy / 2, 0]])
        m = np.array(obj.evaluated_get(depsgraph).matrix_world, np.float64)
        if np.linalg.det(m[:3, :3]) < 0:
            local = local[::-1]
        world = local @ m[:3, :3].T + m[:3, 3]
        area = float(np.linalg.norm(np.cross(world[1] - world[0], world[3] - world[0])))
        if not area > 0:
            raise BakeError(f"area light '{obj.name}' has zero area")
        if light.spread < math.pi - 1e-6:
            warnings.append(f"area light '{obj.name}': its spread ({math.degrees(light.spread):.0f}°) is ignored: linespace lights emit over the whole hemisphere")
        lights.append({"vertices": world, "radiance": float(light.energy) / (math.pi * area)})
    return lights, warnings


def bake(context, objects, mode="AO", target="COLOR_ATTRIBUTE", distance=1.0, weighting="COSINE", falloff=False,
         output="ACCESSIBILITY", name="linespace_AO", resolution=1024, margin=16, filepath="", threads=0, weld_distance=1e-5):
    """Bake into `objects` (mesh objects). Returns {"values": {object name: array}, "warnings",
    "summary"}; raises BakeError for what cannot be baked."""
    linespace = _linespace()
    targets = [o for o in objects if o.type == "MESH"]
    if not targets:
        raise BakeError("no mesh object is selected: select the objects to bake into")
    if mode not in ("AO", "SHADOWS") or target not in ("COLOR_ATTRIBUTE", "IMAGE"):
        raise BakeError(f"unknown mode {mode!r} or target {target!r}")
    depsgraph = context.evaluated_depsgraph_get()
    view_layer = context.view_layer
    visible = [o for o in context.scene.objects if o.visible_get(view_layer=view_layer)]
    meshes = [o for o in visible if o.type == "MESH"]
    meshes += [o for o in targets if o not in meshes]
    need_uv = target == "IMAGE"
    vertices, faces, uv, ranges = gather(depsgraph, meshes, targets, need_uv)
    vertices, welded = weld(vertices, float(weld_distance))
    warnings = []
    lights = []
    if mode == "SHADOWS":
        lights, warnings = area_lights(depsgraph, visible)
        if not lights:
            raise BakeError("the scene has no visible Square or Rectangle area light to bake the shadows of")
    sc = linespace.Scene.from_arrays(vertices, faces, lights=lights or None, ao={"delta": float(distance)})
    kw = dict(threads=threads or None)
    if mode == "AO":
        kw.update(delta=float(distance), falloff=bool(falloff), weighting=weighting.lower(), complement=output == "ACCESSIBILITY")
    lmode = "ao" if mode == "AO" else "shadows"
    tris = np.concatenate([np.arange(r[2], r[2] + r[3]) for r in ranges.values()])
    values = {}
    if target == "COLOR_ATTRIBUTE":
        v = sc.bake(lmode, per="vertex", triangles=tris, **kw)
        for obj in targets:
            s, n, _, _ = ranges[obj.name]
            vals = np.asarray(v[s:s + n], np.float32)
            me = obj.data
            attr = me.color_attributes.get(name)
            if attr is not None and (attr.domain != "POINT" or attr.data_type != "FLOAT_COLOR"):
                me.color_attributes.remove(attr)
                attr = None
            if attr is None:
                attr = me.color_attributes.new(name=name, type="FLOAT_COLOR", domain="POINT")
            rgba = np.ones((n, 4), np.float32)
            rgba[:, :3] = vals[:, None]
            attr.data.foreach_set("color", rgba.ravel())
            me.color_attributes.active_color = attr
            me.update()
            values[obj.name] = vals
        summary = f"linespace: baked {lmode} into colour attribute '{name}' of {len(targets)} objects"
    else:
        img = sc.bake(lmode, per="texel", uv=uv, triangles=tris, resolution=int(resolution), padding=int(margin), **kw)
        area = sc.stats["lightmap"]["uv_area"]
        if area > 1.0 + 1e-6:
            warnings.append(f"the UV maps overlap (their area is {area:.2f} of the image): pixels shared by several faces get their mean; use Lightmap Pack for a lightmap")
        import bpy

        image = bpy.data.images.get(name)
        if image is not None and tuple(image.size) != (resolution, resolution):
            bpy.data.images.remove(image)
            image = None
        if image is None:
            image = bpy.data.images.new(name, resolution, resolution, alpha=True, float_buffer=True)
            image.colorspace_settings.is_data = True
        rgba = np.ones((resolution, resolution, 4), np.float32)
        rgba[..., :3] = img[::-1, :, None]  # Blender's rows start at the bottom
        image.pixels.foreach_set(rgba.ravel())
        image.update()
        if filepath:
            image.filepath_raw = bpy.path.abspath(filepath)
            image.file_format = "OPEN_EXR"
            image.save()
        values["image"] = img
        summary = f"linespace: baked {lmode} into image '{name}' ({resolution}x{resolution}) of {len(targets)} objects"
    if welded:
        summary += f" ({welded} vertices welded within {weld_distance:g})"
    return {"values": values, "warnings": warnings, "summary": summary, "welded": welded}
