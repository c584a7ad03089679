"""Run inside Blender (blender -b --factory-startup --python blender_bounds.py -- OUT.json ISO FILE...):
imports each file with Blender's own importer at its default settings and writes the world-space
bounding box of what came in, as JSON {file: [[xmin, ymin, zmin], [xmax, ymax, zmax]]}.

A .vdb comes in as a volume object; its box is that of Blender's Volume to Mesh modifier at the
iso value (the surface Blender would draw at that threshold), since a volume object's own
bounding box is that of its 8^3 leaf nodes.
"""

import json
import sys

import bpy
import numpy

# Debian's Blender 3.4 glTF importer uses numpy.bool, which numpy 1.24 removed.
if not hasattr(numpy, "bool"):
    numpy.bool = bool


def new_objects(importer):
    before = set(bpy.data.objects)
    importer()
    return [o for o in bpy.data.objects if o not in before]


def mesh_bounds(objects):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    points = []
    for obj in objects:
        evaluated = obj.evaluated_get(depsgraph)
        mesh = evaluated.to_mesh()
        points += [evaluated.matrix_world @ v.co for v in mesh.vertices]
        evaluated.to_mesh_clear()
    if not points:
        raise RuntimeError("nothing with vertices came in")
    return [[min(p[a] for p in points) for a in range(3)], [max(p[a] for p in points) for a in range(3)]]


def import_vdb(path, iso):
    volumes = new_objects(lambda: bpy.ops.object.volume_import(filepath=path))
    host = bpy.data.objects.new("volume_surface", bpy.data.meshes.new("volume_surface"))
    bpy.context.scene.collection.objects.link(host)
    modifier = host.modifiers.new("surface", "VOLUME_TO_MESH")
    modifier.object = volumes[0]
    modifier.grid_name = "density"
    modifier.threshold = iso
    modifier.resolution_mode = "GRID"
    modifier.adaptivity = 0.0
    return [host]


IMPORTERS = {
    ".glb": lambda path: bpy.ops.import_scene.gltf(filepath=path),
    ".obj": lambda path: bpy.ops.wm.obj_import(filepath=path),
    ".stl": lambda path: bpy.ops.import_mesh.stl(filepath=path),
    ".ply": lambda path: bpy.ops.import_mesh.ply(filepath=path),
}


def main(out, iso, paths):
    bounds = {}
    for path in paths:
        bpy.ops.wm.read_factory_settings(use_empty=True)
        extension = path[path.rfind("."):].lower()
        if extension == ".vdb":
            objects = import_vdb(path, iso)
        else:
            objects = new_objects(lambda: IMPORTERS[extension](path))
        bounds[path] = mesh_bounds([o for o in objects if o.type == "MESH"])
    with open(out, "w") as f:
        json.dump(bounds, f)


arguments = sys.argv[sys.argv.index("--") + 1:]
main(arguments[0], float(arguments[1]), arguments[2:])
