"""Repack FlightHelmet for the repository: TANGENT attributes dropped (glTF 2.0 says a
client computes MikkTSpace tangents when a primitive has none, as bake does), and the
remaining accessors tightly packed into two buffers of under 2 MiB each."""
import json, struct, sys, os
src, dst = sys.argv[1], sys.argv[2]
g = json.load(open(os.path.join(src, "FlightHelmet.gltf")))
blob = open(os.path.join(src, "FlightHelmet.bin"), "rb").read()
sizes = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
ncomp = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
used = []
for m in g["meshes"]:
    for p in m["primitives"]:
        p["attributes"].pop("TANGENT", None)
        for a in list(p["attributes"].values()) + [p["indices"]]:
            if a not in used:
                used.append(a)
def data(ai):
    a = g["accessors"][ai]; bv = g["bufferViews"][a["bufferView"]]
    el = sizes[a["componentType"]] * ncomp[a["type"]]
    stride = bv.get("byteStride", el)
    start = bv.get("byteOffset", 0) + a.get("byteOffset", 0)
    return b"".join(blob[start + i * stride: start + i * stride + el] for i in range(a["count"])), bv.get("target")
bufs = [bytearray(), bytearray()]
views = []
limit = 1_900_000
for ai in used:
    d, target = data(ai)
    k = 0 if len(bufs[0]) + len(d) <= limit else 1
    b = bufs[k]
    while len(b) % 4:
        b.append(0)
    v = {"buffer": k, "byteOffset": len(b), "byteLength": len(d)}
    if target is not None:
        v["target"] = target
    b.extend(d)
    views.append(v)
    acc = g["accessors"][ai]
    acc["bufferView"] = len(views) - 1
    acc.pop("byteOffset", None)
# Accessors no longer used (the tangents) are dropped and the indices renumbered.
remap = {old: new for new, old in enumerate(used)}
g["accessors"] = [g["accessors"][old] for old in used]
for m in g["meshes"]:
    for p in m["primitives"]:
        p["attributes"] = {k: remap[v] for k, v in p["attributes"].items()}
        p["indices"] = remap[p["indices"]]
g["bufferViews"] = views
names = ["FlightHelmet_geometry0.bin", "FlightHelmet_geometry1.bin"]
g["buffers"] = [{"uri": n, "byteLength": len(b)} for n, b in zip(names, bufs)]
os.makedirs(dst, exist_ok=True)
for n, b in zip(names, bufs):
    open(os.path.join(dst, n), "wb").write(b)
json.dump(g, open(os.path.join(dst, "FlightHelmet.gltf"), "w"), indent=1)
print([len(b) for b in bufs], len(used), "accessors")
