# ---- fixed part of a script written by `fumee cycles` (src/cycles/script_body.py) ----
# Builds the scene described by SCENE (above) in Blender Cycles and renders a linear
# float EXR. Run with `blender -b --factory-startup --python-exit-code 2 -P script.py`
# (Blender 3.4+) or `python3 script.py` (the bpy module, e.g. bpy 5.0.1).
# Optional arguments after `--`: --seed N, --samples N, --output OUT.exr.
import json
import os
import sys
import time

import bpy
from mathutils import Matrix


def say(msg):
    print("fumee-cycles: " + msg, flush=True)


def fail(msg):
    print("fumee-cycles: error: " + msg, file=sys.stderr, flush=True)
    sys.exit(2)


def unsupported(msg):
    """This Blender cannot do what the options ask: stop before rendering (fumee exits 2)."""
    print("fumee-cycles: error: unsupported: " + msg, file=sys.stderr, flush=True)
    sys.exit(2)


def parse_args(argv):
    args = argv[argv.index("--") + 1:] if "--" in argv else []
    out = {}
    i = 0
    while i < len(args):
        key = args[i]
        if key not in ("--seed", "--samples", "--output") or i + 1 >= len(args):
            fail("unknown or incomplete argument %r (known: --seed N, --samples N, --output OUT.exr)" % key)
        out[key[2:]] = args[i + 1]
        i += 2
    return out


def version():
    return tuple(bpy.app.version[:2])


def voxel_centre_of_this_blender():
    # Measured (shared/docs/CYCLES.md): Cycles 3.4 samples voxel i at i+1/2, Cycles 5.0 at i.
    return "openvdb" if version() >= (5, 0) else "cycles"


def resolve(root, path):
    obj = root
    for part in path[:-1]:
        obj = getattr(obj, part)
    return obj, path[-1]


def apply_settings(scene, settings):
    for path, value, required in settings:
        obj, attr = resolve(scene, path.split("."))
        if not hasattr(obj, attr):
            if required:
                fail("this Blender has no setting %s, which the comparison needs" % path)
            continue
        setattr(obj, attr, value)
        got = getattr(obj, attr)
        if isinstance(value, float) and abs(got - value) > 1e-6 * max(1.0, abs(value)):
            fail("setting %s = %r did not hold (reads %r)" % (path, value, got))


def check_denoiser(scene):
    """Refuses a Blender built without OpenImageDenoise (Debian's 3.4) before any work."""
    try:
        import _cycles
        with_oidn = bool(getattr(_cycles, "with_openimagedenoise", False))
    except ImportError:
        with_oidn = False
    if not with_oidn:
        unsupported("--denoise needs OpenImageDenoise, but Blender %s (%s) was built without it; "
                    "run with bpy 5.0 instead (fumee cycles --bpy; install with scripts/install-deps --bpy)"
                    % (bpy.app.version_string, bpy.app.binary_path or sys.executable))


def apply_denoiser(scene, spec):
    """Cycles' OpenImageDenoise on the beauty with the albedo and normal passes; every
    required setting is read back (an enum that does not hold means no such denoiser)."""
    for path, value in spec["settings"]:
        obj, attr = resolve(scene, path.split("."))
        if not hasattr(obj, attr):
            unsupported("--denoise: Blender %s has no setting %s" % (bpy.app.version_string, path))
        try:
            setattr(obj, attr, value)
        except TypeError as exc:
            unsupported("--denoise: Blender %s refuses %s = %r (%s)" % (bpy.app.version_string, path, value, exc))
        if getattr(obj, attr) != value:
            unsupported("--denoise: %s = %r did not hold in Blender %s (reads %r)"
                        % (path, value, bpy.app.version_string, getattr(obj, attr)))
    for path, value in spec["optional"]:
        obj, attr = resolve(scene, path.split("."))
        if hasattr(obj, attr):
            setattr(obj, attr, value)
    for layer in scene.view_layers:
        layer.cycles.use_denoising = True
    if not scene.cycles.use_denoising:
        fail("--denoise: cycles.use_denoising did not hold")


def denoiser_report(scene, spec):
    """The denoiser settings as Cycles reads them back (None when not denoising)."""
    if spec is None:
        return None
    out = {}
    for path, _ in list(spec["settings"]) + list(spec["optional"]):
        obj, attr = resolve(scene, path.split("."))
        if hasattr(obj, attr):
            out[path] = getattr(obj, attr)
    return out


def node_tree(mat):
    mat.use_nodes = True
    nt = mat.node_tree
    for n in list(nt.nodes):
        nt.nodes.remove(n)
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    out.target = "CYCLES"
    return nt, out


def surface_material(name, albedo, emission):
    """Lambert (Diffuse BSDF, roughness 0) plus an optional Emission shader (radiance)."""
    mat = bpy.data.materials.new(name)
    nt, out = node_tree(mat)
    diff = nt.nodes.new("ShaderNodeBsdfDiffuse")
    diff.inputs["Color"].default_value = (albedo[0], albedo[1], albedo[2], 1.0)
    diff.inputs["Roughness"].default_value = 0.0
    shader = diff.outputs["BSDF"]
    strength = max(emission)
    if strength > 0.0:
        em = nt.nodes.new("ShaderNodeEmission")
        em.inputs["Color"].default_value = tuple(c / strength for c in emission) + (1.0,)
        em.inputs["Strength"].default_value = strength
        add = nt.nodes.new("ShaderNodeAddShader")
        nt.links.new(shader, add.inputs[0])
        nt.links.new(em.outputs["Emission"], add.inputs[1])
        shader = add.outputs["Shader"]
        if hasattr(mat.cycles, "emission_sampling"):
            mat.cycles.emission_sampling = "BOTH"
    nt.links.new(shader, out.inputs["Surface"])
    return mat


def volume_material(name, v):
    """sigma_s = C_s*D_s and sigma_a = (1-C_a)*D_a with D = k * grid value (Attribute node)."""
    mat = bpy.data.materials.new(name)
    nt, out = node_tree(mat)
    attr = nt.nodes.new("ShaderNodeAttribute")
    attr.attribute_name = v["grid"]
    if hasattr(attr, "attribute_type"):
        attr.attribute_type = "GEOMETRY"
    shaders = []

    def density(k):
        mul = nt.nodes.new("ShaderNodeMath")
        mul.operation = "MULTIPLY"
        nt.links.new(attr.outputs["Fac"], mul.inputs[0])
        mul.inputs[1].default_value = k
        return mul.outputs["Value"]

    ks = max(v["sigma_s"])
    if ks > 0.0:
        sc = nt.nodes.new("ShaderNodeVolumeScatter")
        sc.inputs["Color"].default_value = tuple(c / ks for c in v["sigma_s"]) + (1.0,)
        sc.inputs["Anisotropy"].default_value = v["anisotropy"]
        if hasattr(sc, "phase"):
            sc.phase = "HENYEY_GREENSTEIN"
        nt.links.new(density(ks), sc.inputs["Density"])
        shaders.append(sc.outputs["Volume"])
    ka = max(v["sigma_a"])
    if ka > 0.0:
        ab = nt.nodes.new("ShaderNodeVolumeAbsorption")
        ab.inputs["Color"].default_value = tuple(1.0 - c / ka for c in v["sigma_a"]) + (1.0,)
        nt.links.new(density(ka), ab.inputs["Density"])
        shaders.append(ab.outputs["Volume"])
    em = v.get("emission")
    if em is not None:
        eattr = nt.nodes.new("ShaderNodeAttribute")
        eattr.attribute_name = em["grid"]
        emn = nt.nodes.new("ShaderNodeEmission")
        ke = max(em["scale"])
        emn.inputs["Color"].default_value = tuple(c / ke if ke > 0 else 0.0 for c in em["scale"]) + (1.0,)
        mul = nt.nodes.new("ShaderNodeMath")
        mul.operation = "MULTIPLY"
        nt.links.new(eattr.outputs["Fac"], mul.inputs[0])
        mul.inputs[1].default_value = ke
        nt.links.new(mul.outputs["Value"], emn.inputs["Strength"])
        shaders.append(emn.outputs["Emission"])
    if not shaders:
        fail("volume %s has sigma_t = 0: nothing to render" % v["file"])
    shader = shaders[0]
    for s in shaders[1:]:
        add = nt.nodes.new("ShaderNodeAddShader")
        nt.links.new(shader, add.inputs[0])
        nt.links.new(s, add.inputs[1])
        shader = add.outputs["Shader"]
    nt.links.new(shader, out.inputs["Volume"])
    for key, value in (("volume_interpolation", "LINEAR"), ("homogeneous_volume", False),
                       ("volume_sampling", "MULTIPLE_IMPORTANCE"), ("volume_step_rate", 1.0)):
        if hasattr(mat.cycles, key):
            setattr(mat.cycles, key, value)
    return mat


def link(scene, obj):
    scene.collection.objects.link(obj)


def add_volume(scene, n, v):
    vol = bpy.data.volumes.new("fumee_volume_%d" % n)
    vol.filepath = v["file"]
    if not vol.grids.load():
        fail("%s: Blender cannot read this VDB: %s" % (v["file"], vol.grids.error_message))
    names = [g.name for g in vol.grids]
    needed = [v["grid"]] + ([v["emission"]["grid"]] if v.get("emission") else [])
    for g in needed:
        if g not in names:
            # Cycles would render nothing, silently (CYCLES.md): refuse instead.
            fail("%s: no grid %r (grids: %s)" % (v["file"], g, ", ".join(names)))
    if hasattr(vol.render, "clipping"):
        vol.render.clipping = 0.0
    # WORLD: densities are per metre of the world, as fumee's density_scale. OBJECT
    # divides them by a measure of the object's scale (bpy 5.0.1: a slab scaled by
    # [1, 1.5, 2] lets 42 % too much light through).
    vol.render.space = "WORLD"
    if hasattr(vol.render, "precision"):
        vol.render.precision = "FULL"  # the default HALF rounds every density to 11 bits
    vol.render.step_size = 0.0
    vol.materials.append(volume_material("fumee_volume_%d" % n, v))
    obj = bpy.data.objects.new("fumee_volume_%d" % n, vol)
    obj.matrix_world = Matrix(v["matrix_world"])
    link(scene, obj)


def add_quad(scene, n, q):
    c, u, w = q["corner"], q["edge_u"], q["edge_v"]
    verts = [tuple(c), tuple(c[i] + u[i] for i in range(3)),
             tuple(c[i] + u[i] + w[i] for i in range(3)), tuple(c[i] + w[i] for i in range(3))]
    me = bpy.data.meshes.new("fumee_quad_%d" % n)
    me.from_pydata(verts, [], [(0, 1, 2, 3)])
    me.update()
    me.materials.append(surface_material("fumee_quad_%d" % n, q["albedo"], q["emission"]))
    obj = bpy.data.objects.new("fumee_quad_%d" % n, me)
    link(scene, obj)


def principled_inputs(mat):
    """(albedo value, albedo link, emission value, emission link) of an imported material."""
    albedo, alink, emission, elink = [1.0, 1.0, 1.0], None, [0.0, 0.0, 0.0], None
    if mat is None or not mat.use_nodes:
        return albedo, alink, emission, elink
    for node in mat.node_tree.nodes:
        if node.type != "BSDF_PRINCIPLED":
            continue
        base = node.inputs["Base Color"]
        albedo = list(base.default_value)[:3]
        if base.is_linked:
            alink = base.links[0].from_socket
        ecol = node.inputs.get("Emission Color") or node.inputs.get("Emission")
        strength = node.inputs["Emission Strength"].default_value if "Emission Strength" in node.inputs else 1.0
        emission = [c * strength for c in list(ecol.default_value)[:3]]
        if ecol.is_linked:
            elink = ecol.links[0].from_socket
            if max(emission) <= 0.0:
                emission = [strength] * 3
        break
    return albedo, alink, emission, elink


def add_gltf(scene, n, s):
    try:
        import numpy
        if not hasattr(numpy, "bool"):
            numpy.bool = bool  # Debian's Blender 3.4 importer uses np.bool (removed in numpy 1.24)
    except ImportError:
        pass
    before = set(bpy.data.objects)
    res = bpy.ops.import_scene.gltf(filepath=s["file"])
    if "FINISHED" not in res:
        fail("%s: the glTF importer failed (%s)" % (s["file"], res))
    new = [o for o in bpy.data.objects if o not in before]
    m = Matrix(s["matrix_world"])
    bpy.context.view_layer.update()
    # The importer maps glTF (x, y, z) to (x, -z, y), as fumee does: keep it, then apply
    # fumee's object transform on top.
    for o in new:
        if o.parent is None or o.parent not in new:
            o.matrix_world = m @ o.matrix_world
    done = {}
    for o in new:
        if o.type != "MESH":
            continue
        if len(o.material_slots) == 0:
            o.data.materials.append(None)
        for slot in o.material_slots:
            old = slot.material
            key = old.name if old is not None else None
            if key not in done:
                done[key] = lambert_from_imported(n, old)
            slot.material = done[key]


def lambert_from_imported(n, old):
    """The importer's material with its Principled BSDF replaced by a Diffuse BSDF
    (roughness 0) of the same base colour (value or texture link) plus an Emission shader."""
    if old is None:
        return surface_material("fumee_gltf_%d_default" % n, [1.0, 1.0, 1.0], [0.0, 0.0, 0.0])
    mat = old.copy()
    mat.name = "fumee_gltf_%d_%s" % (n, old.name)
    mat.use_nodes = True
    nt = mat.node_tree
    albedo, alink, emission, elink = principled_inputs(mat)
    for node in list(nt.nodes):
        if node.type in ("BSDF_PRINCIPLED", "OUTPUT_MATERIAL"):
            nt.nodes.remove(node)
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    out.target = "CYCLES"
    diff = nt.nodes.new("ShaderNodeBsdfDiffuse")
    diff.inputs["Color"].default_value = tuple(albedo) + (1.0,)
    diff.inputs["Roughness"].default_value = 0.0
    if alink is not None:
        nt.links.new(alink, diff.inputs["Color"])
    shader = diff.outputs["BSDF"]
    if max(emission) > 0.0:
        em = nt.nodes.new("ShaderNodeEmission")
        em.inputs["Color"].default_value = tuple(emission) + (1.0,)
        em.inputs["Strength"].default_value = 1.0
        if elink is not None:
            # texture × factor: the importer feeds the product into the colour socket
            nt.links.new(elink, em.inputs["Color"])
        add = nt.nodes.new("ShaderNodeAddShader")
        nt.links.new(shader, add.inputs[0])
        nt.links.new(em.outputs["Emission"], add.inputs[1])
        shader = add.outputs["Shader"]
        if hasattr(mat.cycles, "emission_sampling"):
            mat.cycles.emission_sampling = "BOTH"
    nt.links.new(shader, out.inputs["Surface"])
    return mat


def add_light(scene, n, spec):
    ld = bpy.data.lights.new("fumee_light_%d" % n, type=spec["type"])
    ld.energy = spec["energy"]
    ld.color = spec["color"]
    if spec["type"] == "SUN":
        ld.angle = spec["angle"]
    else:
        ld.shadow_soft_size = spec["radius"]
        # Blender 4+: with soft falloff (its default) a point or spot light of radius r is
        # a disk facing the shaded point, as in Cycles 3.4 and fumee (on axis
        # E = I/(d² + r²)); without it, a sphere (E = I/d² outside it): 11 % brighter at
        # d = 3r, measured with bpy 5.0.1.
        if hasattr(ld, "use_soft_falloff"):
            ld.use_soft_falloff = True
    if spec["type"] == "SPOT":
        ld.spot_size = spec["spot_size"]
        ld.spot_blend = spec["spot_blend"]
    if hasattr(ld, "cycles") and hasattr(ld.cycles, "max_bounces"):
        ld.cycles.max_bounces = 1024
    obj = bpy.data.objects.new("fumee_light_%d" % n, ld)
    obj.matrix_world = Matrix(spec["matrix_world"])
    link(scene, obj)


def add_camera(scene, c):
    cd = bpy.data.cameras.new("fumee_camera")
    cd.type = "PERSP"
    cd.sensor_fit = "VERTICAL"
    cd.angle_y = c["angle_y"]
    cd.clip_start = c["clip_start"]
    cd.clip_end = c["clip_end"]
    cd.shift_x = 0.0
    cd.shift_y = 0.0
    obj = bpy.data.objects.new("fumee_camera", cd)
    obj.matrix_world = Matrix(c["matrix_world"])
    link(scene, obj)
    scene.camera = obj


def add_world(scene, w):
    world = bpy.data.worlds.new("fumee_world")
    scene.world = world
    world.use_nodes = True
    nt = world.node_tree
    for node in list(nt.nodes):
        nt.nodes.remove(node)
    bg = nt.nodes.new("ShaderNodeBackground")
    bg.inputs["Color"].default_value = tuple(w["color"]) + (1.0,)
    bg.inputs["Strength"].default_value = w["strength"]
    out = nt.nodes.new("ShaderNodeOutputWorld")
    nt.links.new(bg.outputs["Background"], out.inputs["Surface"])


def main():
    t0 = time.time()
    args = parse_args(sys.argv)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    denoise = SCENE.get("denoise")
    if denoise is not None:
        check_denoiser(scene)
    settings = list(SCENE["settings"])
    if "seed" in args:
        settings.append(["cycles.seed", int(args["seed"]) % 2147483647, True])
    if "samples" in args:
        settings.append(["cycles.samples", int(args["samples"]), True])
    apply_settings(scene, settings)
    output = os.path.abspath(args.get("output", SCENE["output"]))

    blender = bpy.app.version_string
    needed = voxel_centre_of_this_blender()
    say("Blender %s (Cycles), voxel centres of this version: fumee voxel_centre = \"%s\"" % (blender, needed))
    if (5, 0) > version() > (3, 4):
        say("note: the voxel-centre placement was measured for Blender 3.4 (i+1/2) and 5.0 (i) only")
    vc = SCENE["voxel_centre"]
    if vc is not None and vc != needed:
        say("WARNING: the fumee scene uses voxel_centre = \"%s\" but Blender %s needs \"%s\": "
            "the smoke is offset by half a voxel between the two renders" % (vc, blender, needed))

    add_world(scene, SCENE["world"])
    add_camera(scene, SCENE["camera"])
    for n, light in enumerate(SCENE["lights"]):
        add_light(scene, n, light)
    for n, v in enumerate(SCENE["volumes"]):
        add_volume(scene, n, v)
    for n, s in enumerate(SCENE["gltf"]):
        add_gltf(scene, n, s)
    for n, q in enumerate(SCENE["quads"]):
        add_quad(scene, n, q)
    apply_settings(scene, settings)  # importers may change render settings
    if denoise is not None:
        apply_denoiser(scene, denoise)
        say("denoising the beauty with OpenImageDenoise (albedo and normal passes, prefilter %s)"
            % scene.cycles.denoising_prefilter)

    out_dir = os.path.dirname(output) or "."
    tmp = os.path.join(out_dir, ".%s.tmp%d.exr" % (os.path.basename(output), os.getpid()))
    scene.render.filepath = tmp
    scene.render.use_file_extension = False
    t1 = time.time()
    bpy.ops.render.render(write_still=True)
    t2 = time.time()
    if not os.path.exists(tmp):
        fail("Cycles wrote no image (expected %s)" % tmp)
    os.replace(tmp, output)
    denoised = bool(scene.cycles.use_denoising)
    say("wrote %s (%dx%d, %d spp, seed %d%s) in %.2f s (render %.2f s)" % (
        output, scene.render.resolution_x, scene.render.resolution_y, scene.cycles.samples,
        scene.cycles.seed, ", denoised" if denoised else "", t2 - t0, t2 - t1))
    print("FUMEE_CYCLES_RESULT " + json.dumps({
        "blender": blender, "output": output, "voxel_centre_needed": needed,
        "seconds": t2 - t0, "render_seconds": t2 - t1,
        "samples": scene.cycles.samples, "seed": scene.cycles.seed,
        "denoised": denoised, "denoiser": denoiser_report(scene, denoise)}), flush=True)


try:
    main()
except SystemExit:
    raise
except Exception as exc:  # noqa: BLE001 - report any Blender error the same way
    import traceback
    traceback.print_exc()
    fail("%s: %s" % (type(exc).__name__, exc))
