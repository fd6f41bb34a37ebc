#!/usr/bin/env python3
"""Writes examples/exit_corridor/corridor.gltf: a corridor 9 m long (x from -4 to 5),
2.4 m wide (y from 0.3 to 2.7) and 3 m high, closed at the far end, with an exit sign
(material and mesh "ExitSign", emissive green) on the far wall. Z-up coordinates (load
with up_axis = "z"); one embedded buffer. Usage: scripts/exit_corridor_gltf.py [OUT]"""
import base64, json, struct, sys

X0, X1, Y0, Y1, H = -4.0, 5.0, 0.3, 2.7, 3.0


def quad(c, u, v):
    p = [c, [c[i] + u[i] for i in range(3)], [c[i] + u[i] + v[i] for i in range(3)],
         [c[i] + v[i] for i in range(3)]]
    return p, [0, 1, 2, 0, 2, 3]


meshes = {
    # Inward-facing: floor, ceiling, two side walls, far wall.
    "Floor": [quad([X0, Y0, 0], [X1 - X0, 0, 0], [0, Y1 - Y0, 0])],
    "Walls": [
        quad([X0, Y0, H], [0, Y1 - Y0, 0], [X1 - X0, 0, 0]),
        quad([X0, Y0, 0], [0, 0, H], [X1 - X0, 0, 0]),
        quad([X0, Y1, 0], [X1 - X0, 0, 0], [0, 0, H]),
        quad([X1, Y0, 0], [0, Y1 - Y0, 0], [0, 0, H]),
    ],
    # 0.5 m x 0.25 m, 1 cm in front of the far wall, facing -x, top at 2.35 m.
    "ExitSign": [quad([X1 - 0.01, 1.25, 2.1], [0, 0, 0.25], [0, 0.5, 0])],
}
materials = [
    {"name": "Floor", "pbrMetallicRoughness": {"baseColorFactor": [0.35, 0.35, 0.35, 1]}},
    {"name": "Walls", "pbrMetallicRoughness": {"baseColorFactor": [0.7, 0.7, 0.68, 1]}},
    {"name": "ExitSign", "doubleSided": True,
     "pbrMetallicRoughness": {"baseColorFactor": [0.2, 0.2, 0.2, 1]},
     "emissiveFactor": [0.1, 1.0, 0.25],
     "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 20.0}}},
]
buf = b""
views, accessors, gmeshes, nodes = [], [], [], []
for m, (name, quads) in enumerate(meshes.items()):
    pos, idx = [], []
    for p, i in quads:
        base = len(pos)
        pos += p
        idx += [base + k for k in i]
    pb = b"".join(struct.pack("<3f", *q) for q in pos)
    ib = b"".join(struct.pack("<H", k) for k in idx)
    ib += b"\0" * (-len(ib) % 4)
    views.append({"buffer": 0, "byteOffset": len(buf), "byteLength": len(pb), "target": 34962})
    buf += pb
    views.append({"buffer": 0, "byteOffset": len(buf), "byteLength": len(idx) * 2, "target": 34963})
    buf += ib
    lo = [min(q[i] for q in pos) for i in range(3)]
    hi = [max(q[i] for q in pos) for i in range(3)]
    accessors.append({"bufferView": 2 * m, "componentType": 5126, "count": len(pos),
                      "type": "VEC3", "min": lo, "max": hi})
    accessors.append({"bufferView": 2 * m + 1, "componentType": 5123, "count": len(idx),
                      "type": "SCALAR"})
    gmeshes.append({"name": name, "primitives": [
        {"attributes": {"POSITION": 2 * m}, "indices": 2 * m + 1, "material": m}]})
    nodes.append({"name": name, "mesh": m})
doc = {
    "asset": {"version": "2.0", "generator": "fumee scripts/exit_corridor_gltf.py"},
    "extensionsUsed": ["KHR_materials_emissive_strength"],
    "scene": 0, "scenes": [{"nodes": list(range(len(nodes)))}], "nodes": nodes,
    "meshes": gmeshes, "materials": materials, "accessors": accessors, "bufferViews": views,
    "buffers": [{"byteLength": len(buf),
                 "uri": "data:application/octet-stream;base64," + base64.b64encode(buf).decode()}],
}
out = sys.argv[1] if len(sys.argv) > 1 else "examples/exit_corridor/corridor.gltf"
with open(out, "w") as f:
    json.dump(doc, f, indent=1)
    f.write("\n")
print("wrote", out)
