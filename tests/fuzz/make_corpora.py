#!/usr/bin/python3
"""Writes the seed corpora of the parser fuzz targets into tests/fuzz/corpus/<target>/.

Standard library only. Seeds are small valid (and a few nearly valid) inputs, written from
the project's own examples and formats: the scenarios/*.yaml files, the shipped 2F-85 URDF, and
tiny PLY/OBJ/STL/OFF meshes, labelled clouds, dataset JSON files and .abck checkpoints written
here byte by byte from the layouts in core/README.md and engine/src/checkpoint.cpp. The pickle
corpus has its own script (make_pickle_corpus.py). Regression seeds (regression_*) are found by
fuzzing and committed by hand; this script never deletes them.

    tests/fuzz/make_corpora.py [TARGET...]      default: every target below
"""
import glob
import json
import os
import struct
import sys
import zlib

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


def writer(target):
    out = os.path.join(HERE, "corpus", target)
    os.makedirs(out, exist_ok=True)

    def write(name, data):
        if isinstance(data, str):
            data = data.encode()
        with open(os.path.join(out, name), "wb") as f:
            f.write(data)
    return write


# ---------------------------------------------------------------- scenario / protocol (YAML)

PROTOCOL_DEFAULTS = [
    ("time_step_s", "0.004166666666666667"), ("solver_iterations", "50"),
    ("gravity_m_s2", "9.81"), ("friction", "1"), ("spawn_penetration_tolerance_m", "0.001"),
    ("close_speed_m_s", "0.1"), ("close_force_n", "80"), ("close_timeout_s", "1"),
    ("stall_speed_m_s", "0.004"), ("stall_time_s", "0.04"), ("squeeze_ramp_s", "0.05"),
    ("settle_s", "0.1"), ("lift_height_m", "0.1"), ("lift_duration_s", "0.4"),
    ("shake_translation_m", "0.03"), ("shake_rotation_rad", "0.2"),
    ("shake_frequency_hz", "4"), ("shake_cycles", "2"), ("hold_s", "0.1"),
    ("success_max_translation_m", "0.02"), ("success_max_rotation_rad", "0.35"),
    ("unstable_speed_m_s", "20"),
]


def protocol_yaml(indent=""):
    lines = [indent + "name: shake-v1"]
    lines += [indent + "%s: %s" % kv for kv in PROTOCOL_DEFAULTS]
    return "\n".join(lines) + "\n"


def scenario():
    write = writer("scenario")
    for path in sorted(glob.glob(os.path.join(ROOT, "scenarios", "*.yaml"))):
        with open(path, "rb") as f:
            write("example_" + os.path.basename(path), f.read())
    # Files named here exist in the fuzz target's scratch folder (mesh.obj, labels.ply,
    # model.abck), so these seeds get past path resolution.
    write("mesh_objects.yaml", """name: meshes
seed: 3
threads: 2
model: model.abck
out: runs/meshes
report: false
objects:
  - mesh: {file: mesh.obj, id: cup, scale: 0.001, density: 300, labels: labels.ply, category: mug}
  - mesh:
      file: mesh.obj
      id: cup2
  - generated: {category: knife, count: 2, seed: 9}
queries:
  - grasp
  - {text: hold the handle, ground_truth: grasp}
poses_per_query: 4
sampler: {name: ddpm, steps: 1000, guidance: 0}
""")
    write("protocol_block.yaml", "name: p\nobjects: [{generated: {category: mug}}]\n"
          "queries: [open]\nprotocol:\n" + protocol_yaml("  "))
    write("flow_style.yaml", '{name: f, objects: [{generated: {category: pan, count: 1}}], '
          'queries: ["pour", {text: "wrap grasp"}], sampler: {steps: 5}}\n')
    write("anchors.yaml", "name: a\nobjects:\n  - &o {generated: {category: mug}}\n  - *o\n"
          "queries: [grasp]\n")
    write("unknown_key.yaml", "name: u\nobjectz: []\nqueries: [grasp]\n")
    write("wrong_types.yaml", "name: [1]\nseed: -1\nthreads: x\nobjects: {}\nqueries: 3\n")


def protocol():
    write = writer("protocol")
    write("defaults.yaml", protocol_yaml())
    write("wrapped.yaml", "protocol:\n" + protocol_yaml("  "))
    write("partial.yaml", "friction: 0.5\nshake_cycles: 0\nhold_s: 0\n")
    write("flow.yaml", "{time_step_s: 1.0e-3, solver_iterations: 10, gravity_m_s2: 0}\n")
    write("bad_values.yaml", "time_step_s: .inf\nclose_force_n: -1\nshake_cycles: 1.5\n"
          "name: other\n")
    write("empty.yaml", "")


# ---------------------------------------------------------------- PLY clouds

def cloud_points(n):
    pts = []
    for i in range(n):
        pts.append(((i % 3) * 0.01, (i % 5) * 0.02 - 0.04, i * 0.003))
    return pts


def labelled_cloud(fmt, n=12, normals=True, comments=True):
    affs = [("grasp", "grasp_region_grasp", 1, "grasp"),
            ("wrap_grasp", "grasp_region_wrap_grasp", 1, "wrap grasp"),
            ("pour", "grasp_region_pour", 0, "pour")]
    head = ["ply", "format %s 1.0" % fmt, "comment affordbench labelled cloud 1 (O frame, metres)"]
    if comments:
        head += ["comment affordance %s %s %d %s" % a for a in affs]
    head += ["element vertex %d" % n, "property float x", "property float y", "property float z"]
    if normals:
        head += ["property float nx", "property float ny", "property float nz"]
    for a in affs:
        head += ["property uchar " + a[0], "property uchar " + a[1]]
    head += ["end_header"]
    out = ("\n".join(head) + "\n").encode()
    rows = []
    for i, p in enumerate(cloud_points(n)):
        vals = list(p) + ([0.0, 0.0, 1.0] if normals else [])
        labels = [(i + k) % 2 for k in range(6)]
        rows.append((vals, labels))
    if fmt == "ascii":
        out += b"".join((" ".join("%g" % v for v in vals) + " " +
                         " ".join(str(b) for b in labels) + "\n").encode()
                        for vals, labels in rows)
    else:
        e = "<" if fmt == "binary_little_endian" else ">"
        for vals, labels in rows:
            out += struct.pack(e + "%df" % len(vals), *vals) + bytes(labels)
    return out


def ply_cloud():
    write = writer("ply_cloud")
    write("binary_le.ply", labelled_cloud("binary_little_endian"))
    write("binary_be.ply", labelled_cloud("binary_big_endian", n=5))
    write("ascii.ply", labelled_cloud("ascii", n=6))
    write("ascii_no_normals.ply", labelled_cloud("ascii", n=4, normals=False))
    write("no_comments.ply", labelled_cloud("binary_little_endian", n=4, comments=False))
    # A foreign cloud: double coordinates, colours, an int label, a face element after it.
    write("foreign_double.ply", "ply\nformat ascii 1.0\nobj_info scanner\nelement vertex 3\n"
          "property double x\nproperty double y\nproperty double z\nproperty uchar red\n"
          "property int label\nproperty uchar handle\nelement face 1\n"
          "property list uchar int vertex_indices\nend_header\n"
          "0 0 0 255 1 1\n1 0 0 0 2 0\n0 1 0 9 3 1\n3 0 1 2\n")
    write("truncated.ply", labelled_cloud("binary_little_endian")[:-7])
    write("nan.ply", "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\n"
          "property float y\nproperty float z\nend_header\n0 0 0\nnan 1 inf\n")


# ---------------------------------------------------------------- meshes

CUBE_V = [(x, y, z) for x in (0, 0.05) for y in (0, 0.05) for z in (0, 0.05)]
CUBE_F = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
TETRA_V = [(0, 0, 0), (0.04, 0, 0), (0, 0.04, 0), (0, 0, 0.04)]
TETRA_F = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]


def obj_text(parts):
    out, base = [], 1
    for name, verts, faces in parts:
        out.append("o " + name)
        out += ["v %g %g %g" % v for v in verts]
        out += ["f " + " ".join(str(base + i) for i in f) for f in faces]
        base += len(verts)
    return "\n".join(out) + "\n"


def triangles(verts, faces):
    for f in faces:
        for k in range(1, len(f) - 1):
            yield verts[f[0]], verts[f[k]], verts[f[k + 1]]


def stl_ascii(verts, faces):
    out = ["solid t"]
    for a, b, c in triangles(verts, faces):
        out += ["facet normal 0 0 0", " outer loop"]
        out += ["  vertex %g %g %g" % p for p in (a, b, c)]
        out += [" endloop", "endfacet"]
    return "\n".join(out + ["endsolid t"]) + "\n"


def stl_binary(verts, faces):
    tris = list(triangles(verts, faces))
    out = b"affordbench fuzz seed".ljust(80, b" ") + struct.pack("<I", len(tris))
    for t in tris:
        out += struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *p) for p in t) + b"\0\0"
    return out


def ply_mesh(verts, faces, fmt):
    head = "ply\nformat %s 1.0\nelement vertex %d\nproperty float x\nproperty float y\n" \
           "property float z\nelement face %d\nproperty list uchar int vertex_indices\n" \
           "end_header\n" % (fmt, len(verts), len(faces))
    if fmt == "ascii":
        body = "".join("%g %g %g\n" % v for v in verts)
        body += "".join("%d %s\n" % (len(f), " ".join(map(str, f))) for f in faces)
        return head + body
    out = head.encode()
    for v in verts:
        out += struct.pack("<3f", *v)
    for f in faces:
        out += struct.pack("<B%di" % len(f), len(f), *f)
    return out


def off_text(verts, faces):
    return "OFF\n%d %d 0\n" % (len(verts), len(faces)) + \
        "".join("%g %g %g\n" % v for v in verts) + \
        "".join("%d %s\n" % (len(f), " ".join(map(str, f))) for f in faces)


def mesh():
    write = writer("mesh")
    # Byte 0: bits 0-1 extension (0 obj, 1 stl, 2 ply, 3 off), bits 2-3 mode (0 hull, 1 auto,
    # 2 decompose); see fuzz_mesh.cpp.
    def put(name, ext, mode, data):
        if isinstance(data, str):
            data = data.encode()
        write(name, bytes([ext | (mode << 2)]) + data)
    # A cube whose top face is dented to a point inside it: closed, one part, concave.
    dent_v = CUBE_V + [(0.025, 0.025, 0.02)]
    dent_f = [f for f in CUBE_F if f != (2, 6, 7, 3)] + [(2, 6, 8), (6, 7, 8), (7, 3, 8),
                                                        (3, 2, 8)]
    put("cube_hull.obj", 0, 0, obj_text([("cube", CUBE_V, CUBE_F)]))
    put("two_parts_auto.obj", 0, 1, obj_text([("cube", CUBE_V, CUBE_F),
                                              ("tetra", [(x + 0.1, y, z) for x, y, z in TETRA_V],
                                               TETRA_F)]))
    put("cube_decompose.obj", 0, 2, "# comment\nmtllib none.mtl\ng box\n" +
        "".join("v %g %g %g\n" % v for v in CUBE_V) + "vn 0 0 1\nvt 0 0\n" +
        "".join("f %d/1/1 %d/1/1 %d/1/1 %d/1/1\n" % tuple(i + 1 for i in f) for f in CUBE_F))
    put("tetra_ascii.stl", 1, 1, stl_ascii(TETRA_V, TETRA_F))
    put("cube_binary.stl", 1, 0, stl_binary(CUBE_V, CUBE_F))
    put("cube_ascii.ply", 2, 1, ply_mesh(CUBE_V, CUBE_F, "ascii"))
    put("tetra_binary.ply", 2, 2, ply_mesh(TETRA_V, TETRA_F, "binary_little_endian"))
    put("cube.off", 3, 0, off_text(CUBE_V, CUBE_F))
    put("points_only.obj", 0, 1, "v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2\n")
    put("flat.obj", 0, 1, "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n")
    put("stl_lies.stl", 1, 0, stl_binary(TETRA_V, TETRA_F)[:80] + struct.pack("<I", 10**7))
    put("ply_lies.ply", 2, 0, "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
        "property float y\nproperty float z\nelement face 10000000\n"
        "property list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    put("dented_auto.obj", 0, 1, obj_text([("dented", dent_v, dent_f)]))
    put("dented_decompose.ply", 2, 2, ply_mesh(dent_v, dent_f, "ascii"))


# ---------------------------------------------------------------- URDF

def urdf():
    write = writer("urdf")
    with open(os.path.join(ROOT, "assets", "grippers", "robotiq_2f85", "robotiq_2f85.urdf")) as f:
        text = f.read()
    write("robotiq_2f85.urdf", text)
    write("minimal.urdf", '<?xml version="1.0"?>\n<robot name="r">\n  <link name="base"/>\n'
          '  <link name="pad"><collision><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry>'
          '<box size="0.01 0.02 0.03"/></geometry></collision><inertial><mass value="0.1"/>'
          '<inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>'
          '</link>\n  <joint name="finger_joint" type="revolute"><parent link="base"/>'
          '<child link="pad"/><axis xyz="1 0 0"/><limit lower="0" upper="0.8" effort="1" '
          'velocity="1"/></joint>\n</robot>\n')
    write("mesh_collision.urdf", '<robot name="m"><link name="a"><collision><geometry>'
          '<mesh filename="package://x/y.stl" scale="1 1 1"/></geometry></collision>'
          '<visual><geometry><cylinder radius="0.1" length="0.2"/></geometry></visual></link>'
          '</robot>')


# ---------------------------------------------------------------- checkpoint (.abck)

LIGHT_CONFIG = {
    "name": "light", "length_scale": 0.1,
    "sa1": {"npoint": 256, "radii": [0.2, 0.4], "nsamples": [16, 32],
            "mlps": [[16, 16, 32], [32, 32, 64]]},
    "sa2": {"npoint": 64, "radii": [0.4, 0.8], "nsamples": [16, 32],
            "mlps": [[64, 64, 128], [64, 96, 128]]},
    "sa3_mlp": [128, 256, 512], "fp3_mlp": [256, 128], "fp2_mlp": [128, 64],
    "fp1_mlp": [64, 64], "point_feature_dim": 128, "text_dim": 256,
    "denoiser_widths": [512, 256, 128], "cloud_net0": [256, 128, 32],
    "text_net0": [128, 64, 32], "diffusion_steps": 1000, "beta_start": 0.0001,
    "beta_end": 0.02, "p_uncond": 0.1, "guidance": 0.2, "eta_init": 2.65926,
}


def abck(header, tensors, version=1):
    """The file without its trailing CRC32 (fuzz_checkpoint.cpp appends it)."""
    header = dict(header)
    header["tensors"] = [{"name": n, "shape": s} for n, s, _ in tensors]
    text = json.dumps(header, separators=(",", ":")).encode()
    payload = b"".join(struct.pack("<%df" % len(v), *v) for _, _, v in tensors)
    return (b"ABCKPT\r\n" + struct.pack("<IIQ", version, 0, len(text)) + text +
            struct.pack("<Q", len(payload)) + payload)


def checkpoint():
    write = writer("checkpoint")
    base = {"config": LIGHT_CONFIG, "text_encoder": "wordnet-v1", "training_state": None}
    tensors = [("backbone.sa1.scale0.linear0.weight", [2, 3], [0.5, -1, 2, 0, 1e-3, 7]),
               ("backbone.sa1.scale0.linear0.bias", [2], [0.1, 0.2]),
               ("scalar", [], [3.0]), ("empty", [0, 4], [])]
    write("tiny.abck", abck(base, tensors))
    state = dict(base, training_state={"epoch": 3, "best": 0.5, "rng": [1, 2, 3]})
    write("training_state.abck", abck(state, tensors + [("optim/step", [1], [3.0])]))
    old = dict(base, config={k: v for k, v in LIGHT_CONFIG.items() if k != "denoiser_widths"})
    write("format1_no_widths.abck", abck(old, tensors[:1]))
    write("no_tensors.abck", abck(base, []))
    write("version2.abck", abck(base, tensors[:1], version=2))
    # A real CRC over the same bytes, then one bit flipped: "!CRC" tells the target to keep
    # the stored checksum, so the mismatch path is seeded too.
    good = abck(base, tensors[:2])
    crc = struct.pack("<I", zlib.crc32(good) & 0xFFFFFFFF)
    write("checksum_ok.abck", good + crc + b"!CRC")
    bad = bytearray(good)
    bad[-1] ^= 1
    write("checksum_bad.abck", bytes(bad) + crc + b"!CRC")


# ---------------------------------------------------------------- dataset JSON

def manifest():
    write = writer("manifest")
    m = {"format": "affordbench-dataset", "version": 1, "seed": 42, "source": "procedural",
         "points_per_cloud": 2048, "affordances": ["cut", "grasp", "wrap grasp"],
         "heldout_phrasings": {"grasp": ["grip"], "cut": []},
         "heldout_categories": ["pan"],
         "objects": [{"id": "mug_0", "category": "mug", "split": "train",
                      "cloud": "objects/mug_0.ply", "grasps": "objects/mug_0.grasps.json"},
                     {"id": "pan_0", "category": "pan", "split": "heldout_category",
                      "cloud": "objects/pan_0.ply", "grasps": "objects/pan_0.grasps.json"}]}
    write("manifest.json", json.dumps(m, indent=1))
    write("manifest_escape.json", json.dumps(dict(m, objects=[dict(m["objects"][0],
                                                                   cloud="../x.ply")])))
    g = {"format": "affordbench-grasps", "version": 1, "object": "mug_0", "category": "mug",
         "protocol": "shake-v1",
         "pose_convention": "X_OG [qx,qy,qz,qw,tx,ty,tz], quaternion scalar-last, metres",
         "candidates": [{"pose": [0, 0, 0, 1, 0.01, 0.02, 0.1], "outcome": "success",
                         "contacts_after_close": [[0, 0.01, 0, 0.1, 1, 0, 0, 0.02],
                                                  [1, -0.01, 0, 0.1, -1, 0, 0, 0.02]],
                         "contacts_final": []},
                        {"pose": [0.7071067811865476, 0, 0, 0.7071067811865476, 0, 0, 0.2],
                         "outcome": "slipped", "contacts_after_close": [],
                         "contacts_final": []}],
         "affordances": {"grasp": [0], "wrap grasp": [0, 1]}}
    write("grasps.json", json.dumps(g, indent=1))
    write("grasps_bad_index.json", json.dumps(dict(g, affordances={"grasp": [2, -1]})))
    write("not_object.json", "[1, 2.5e400, \"\\u00e9\", null, true]")


TARGETS = {"scenario": scenario, "protocol": protocol, "ply_cloud": ply_cloud, "mesh": mesh,
           "urdf": urdf, "checkpoint": checkpoint, "manifest": manifest}


def main(argv):
    for name in argv or sorted(TARGETS):
        if name not in TARGETS:
            print("unknown target " + name, file=sys.stderr)
            return 2
        TARGETS[name]()
        folder = os.path.join(HERE, "corpus", name)
        total = sum(os.path.getsize(os.path.join(folder, f)) for f in os.listdir(folder))
        print("%-10s %3d seeds, %6d bytes" % (name, len(os.listdir(folder)), total))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
