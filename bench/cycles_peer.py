"""regolith's Blender/Cycles peer: the PoliMi minor-body generator's scene, set up by this project.

Run by `regolith bench --blender` (needs Blender 3.x, Debian package `blender`):

    blender -b --factory-startup --python bench/cycles_peer.py -- MODEL OUT [options]

OUT ending in .exr gets the linear render (float32, for error measurements); anything else an
8-bit grey PNG as the PoliMi tool writes. Prints `SETUP_S s` and `RENDER_S s` (Cycles' own
render time, without Blender's start-up and the scene set-up).

The scene follows Buonagura, Pugliatti and Topputo's generator (the settings of its Table 1 and
its Section 2): the model inscribed in a 1 m sphere,
Catmull-Clark twice below 10,000 vertices, smooth shading, a grey non-specular BSDF of constant
albedo, the Sun as a directional light of strength 1, black world, camera at four radii with
Blender's 50 mm lens (39.6 deg), Cycles path tracing at 128 samples, up to 1024 bounces. The
geometry matches `regolith bench`: camera on -y looking at the centre with +z up, the Sun from
Euler XYZ (60, 0, -30) deg (phase 41.4 deg).

--procedural adds the generator's surface: a noise texture times Voronoi crater cells into a
bump node, and boulders scattered by three hair particle systems (small / medium / large) from
a library of 50 rocks (icospheres, randomly stretched, displaced and cut by planes).
"""
import math
import random
import sys
import time

import bmesh
import bpy


def parse(argv):
    args = dict(res=1024, spp=128, bounces=1024, seed=0, threads=0, albedo=0.18, small=300000,
                medium=800, large=8, bsdf="principled", filter="gaussian", filter_width=1.5,
                distance=4.0, adaptive=False, procedural=False)
    positional = []
    it = iter(argv)
    for a in it:
        if a in ("--procedural", "--adaptive"):
            args[a[2:]] = True
        elif a.startswith("--"):
            key = a[2:].replace("-", "_")
            if key not in args:
                sys.exit(f"cycles_peer.py: unknown option {a}")
            value = next(it, None)
            if value is None:
                sys.exit(f"cycles_peer.py: {a} needs a value")
            args[key] = type(args[key])(value)
        else:
            positional.append(a)
    if len(positional) != 2:
        sys.exit("cycles_peer.py: expected MODEL OUT after --")
    args["model"], args["out"] = positional
    return args


def load_body(path):
    """Imports the model and inscribes it in a unit sphere (the generator's Sec. 2.1)."""
    if path.lower().endswith(".ply"):
        bpy.ops.import_mesh.ply(filepath=path)
    else:
        bpy.ops.import_scene.obj(filepath=path, axis_forward="Y", axis_up="Z")
    body = bpy.context.selected_objects[0]
    bpy.context.view_layer.objects.active = body
    radius = max(v.co.length for v in body.data.vertices)
    body.scale = (1.0 / radius,) * 3
    body.rotation_euler = (0.0, 0.0, 0.0)
    bpy.ops.object.transform_apply(location=False, rotation=True, scale=True)
    if len(body.data.vertices) < 10000:
        for _ in range(2):
            mod = body.modifiers.new("catmull-clark", "SUBSURF")
            mod.levels = mod.render_levels = 1
            bpy.ops.object.modifier_apply(modifier=mod.name)
    bpy.ops.object.shade_smooth()
    return body


def surface_material(a):
    """Grey constant-albedo surface; with --procedural the noise/crater bump of the generator."""
    mat = bpy.data.materials.new("regolith-surface")
    mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    out = nodes["Material Output"]
    for n in list(nodes):
        if n != out:
            nodes.remove(n)
    grey = (a["albedo"], a["albedo"], a["albedo"], 1.0)
    if a["bsdf"] == "diffuse":
        # Oren-Nayar with roughness 0 is Lambert: the law regolith's bench renders.
        bsdf = nodes.new("ShaderNodeBsdfDiffuse")
        bsdf.inputs["Color"].default_value = grey
        bsdf.inputs["Roughness"].default_value = 0.0
    else:
        bsdf = nodes.new("ShaderNodeBsdfPrincipled")
        bsdf.inputs["Base Color"].default_value = grey
        bsdf.inputs["Specular"].default_value = 0.0
        bsdf.inputs["Roughness"].default_value = 1.0
    links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    if a["procedural"]:
        noise = nodes.new("ShaderNodeTexNoise")
        noise.inputs["Scale"].default_value = 40.0
        noise.inputs["Detail"].default_value = 12.0
        height = noise.outputs["Fac"]
        # Craters at two sizes: Voronoi distance through a ramp is 0 in a cell's middle and 1
        # from a quarter of the cell outward; (noise - craters) * craters digs the bowls.
        for scale in (8.0, 30.0):
            cells = nodes.new("ShaderNodeTexVoronoi")
            cells.inputs["Scale"].default_value = scale
            ramp = nodes.new("ShaderNodeValToRGB")
            ramp.color_ramp.elements[0].position = 0.0
            ramp.color_ramp.elements[1].position = 0.25
            links.new(cells.outputs["Distance"], ramp.inputs["Fac"])
            dig = nodes.new("ShaderNodeMath")
            dig.operation = "SUBTRACT"
            links.new(height, dig.inputs[0])
            links.new(ramp.outputs["Color"], dig.inputs[1])
            keep = nodes.new("ShaderNodeMath")
            keep.operation = "MULTIPLY"
            links.new(dig.outputs["Value"], keep.inputs[0])
            links.new(ramp.outputs["Color"], keep.inputs[1])
            height = keep.outputs["Value"]
        bump = nodes.new("ShaderNodeBump")
        bump.inputs["Strength"].default_value = 0.6
        links.new(height, bump.inputs["Height"])
        links.new(bump.outputs["Normal"], bsdf.inputs["Normal"])
    return mat


def rock_library(mat, count=50, seed=7):
    """Irregular, faceted rocks: stretched and displaced icospheres cut by a few random planes."""
    rng = random.Random(seed)
    rocks = bpy.data.collections.new("rocks")
    bpy.context.scene.collection.children.link(rocks)
    for k in range(count):
        bm = bmesh.new()
        bmesh.ops.create_icosphere(bm, subdivisions=2, radius=1.0)
        for v in bm.verts:
            v.co *= 1.0 + 0.3 * (rng.random() - 0.5)
        for _ in range(3):
            normal = [rng.gauss(0, 1) for _ in range(3)]
            norm = math.sqrt(sum(c * c for c in normal)) or 1.0
            normal = [c / norm for c in normal]
            depth = rng.uniform(0.55, 0.85)
            bmesh.ops.bisect_plane(bm, geom=bm.verts[:] + bm.edges[:] + bm.faces[:], dist=1e-6,
                                   plane_co=[c * depth for c in normal], plane_no=normal,
                                   clear_outer=True)
            bmesh.ops.contextual_create(bm, geom=[e for e in bm.edges if e.is_boundary])
        mesh = bpy.data.meshes.new(f"rock{k}")
        bm.to_mesh(mesh)
        bm.free()
        rock = bpy.data.objects.new(f"rock{k}", mesh)
        rock.scale = (1.0, rng.uniform(0.5, 1.0), rng.uniform(0.4, 0.9))
        rock.location = (100.0, 100.0, 100.0)
        mesh.materials.append(mat)
        rocks.objects.link(rock)
    return rocks


def scatter_boulders(body, rocks, a):
    """The generator's three hair particle systems, rocks picked at random from the library."""
    for index, (name, count, size) in enumerate(
            (("small", a["small"], 0.004), ("medium", a["medium"], 0.015), ("large", a["large"], 0.06))):
        if count <= 0:
            continue
        mod = body.modifiers.new(name, "PARTICLE_SYSTEM")
        ps = mod.particle_system.settings
        ps.type = "HAIR"
        ps.count = count
        ps.use_advanced_hair = True
        ps.render_type = "COLLECTION"
        ps.instance_collection = rocks
        ps.use_collection_pick_random = True
        ps.particle_size = size
        ps.size_random = 1.0
        ps.use_rotations = True
        ps.rotation_mode = "NOR"
        ps.rotation_factor_random = 1.0
        ps.phase_factor_random = 2.0
        mod.particle_system.seed = a["seed"] + index + 1


def camera_and_sun(a):
    sc = bpy.context.scene
    cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    cam.data.lens = 50.0
    cam.data.sensor_fit = "HORIZONTAL"
    cam.data.sensor_width = 36.0
    cam.location = (0.0, -a["distance"], 0.0)
    cam.rotation_euler = (math.pi / 2, 0.0, 0.0)
    sc.collection.objects.link(cam)
    sc.camera = cam
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", type="SUN"))
    sun.data.energy = 1.0
    sun.data.angle = math.radians(0.533)
    sun.rotation_euler = (math.radians(60.0), 0.0, math.radians(-30.0))
    sc.collection.objects.link(sun)
    world = bpy.data.worlds.new("black")
    world.color = (0.0, 0.0, 0.0)
    world.use_nodes = False
    sc.world = world


def render_settings(a):
    sc = bpy.context.scene
    sc.render.engine = "CYCLES"
    cy = sc.cycles
    cy.device = "CPU"
    cy.samples = a["spp"]
    cy.seed = a["seed"]
    cy.use_denoising = False
    cy.use_adaptive_sampling = a["adaptive"]
    cy.max_bounces = cy.diffuse_bounces = a["bounces"]
    cy.glossy_bounces = cy.transmission_bounces = cy.volume_bounces = cy.transparent_max_bounces = 0
    cy.caustics_reflective = cy.caustics_refractive = False
    cy.pixel_filter_type = a["filter"].upper()
    cy.filter_width = a["filter_width"]
    if a["threads"] > 0:
        sc.render.threads_mode = "FIXED"
        sc.render.threads = a["threads"]
    sc.render.resolution_x = sc.render.resolution_y = a["res"]
    sc.render.resolution_percentage = 100
    sc.view_settings.view_transform = "Standard"
    sc.view_settings.look = "None"
    settings = sc.render.image_settings
    if a["out"].lower().endswith(".exr"):
        settings.file_format = "OPEN_EXR"
        settings.color_mode = "RGB"
        settings.color_depth = "32"
        settings.exr_codec = "ZIP"
    else:
        settings.file_format = "PNG"
        settings.color_mode = "BW"
        settings.color_depth = "8"
        settings.compression = 15
    sc.render.filepath = a["out"]


def main():
    a = parse(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else [])
    t0 = time.time()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    body = load_body(a["model"])
    mat = surface_material(a)
    body.data.materials.clear()
    body.data.materials.append(mat)
    if a["procedural"]:
        scatter_boulders(body, rock_library(mat, seed=a["seed"] + 7), a)
    camera_and_sun(a)
    render_settings(a)
    t1 = time.time()
    print("SETUP_S %.3f" % (t1 - t0), flush=True)
    bpy.ops.render.render(write_still=True)
    print("RENDER_S %.3f" % (time.time() - t1), flush=True)


main()
