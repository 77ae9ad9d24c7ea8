// Mesh fixtures for the objects tests: shapes built in code and written to a temp dir in the
// formats LoadObjectMesh reads (OBJ, ASCII/binary STL, ASCII/binary PLY, GLB).
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "affordbench/sim/object.h"

namespace affordbench {
namespace fixtures {

// A fresh temp directory per call (removed by the caller via RemoveTree if wanted).
inline std::string MakeTempDir() {
  char pattern[] = "/tmp/affordbench_objects_XXXXXX";
  const char* dir = mkdtemp(pattern);
  return dir ? std::string(dir) : std::string("/tmp");
}

inline void RemoveTree(const std::string& dir) {
  if (dir.rfind("/tmp/affordbench_objects_", 0) == 0) {
    const std::string command = "rm -rf '" + dir + "'";
    [[maybe_unused]] const int rc = std::system(command.c_str());
  }
}

// Axis-aligned box with outward (counter-clockwise) triangles.
inline TriangleMesh Box(const Eigen::Vector3d& size, const Eigen::Vector3d& centre) {
  TriangleMesh m;
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d corner((i & 1) ? 0.5 : -0.5, (i & 2) ? 0.5 : -0.5, (i & 4) ? 0.5 : -0.5);
    m.vertices.push_back(centre + corner.cwiseProduct(size));
  }
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    m.triangles.emplace_back(q[0], q[1], q[2]);
    m.triangles.emplace_back(q[0], q[2], q[3]);
  }
  return m;
}

// Prism over a simple polygon (counter-clockwise in xy, fan-triangulable from vertex 0),
// from z0 to z1.
inline TriangleMesh Prism(const std::vector<Eigen::Vector2d>& polygon, double z0, double z1) {
  TriangleMesh m;
  const int n = static_cast<int>(polygon.size());
  for (const auto& p : polygon) m.vertices.emplace_back(p.x(), p.y(), z0);
  for (const auto& p : polygon) m.vertices.emplace_back(p.x(), p.y(), z1);
  for (int k = 1; k + 1 < n; ++k) {
    m.triangles.emplace_back(0, k + 1, k);          // bottom, facing -z
    m.triangles.emplace_back(n, n + k, n + k + 1);  // top, facing +z
  }
  for (int k = 0; k < n; ++k) {
    const int a = k, b = (k + 1) % n;
    m.triangles.emplace_back(a, b, n + b);
    m.triangles.emplace_back(a, n + b, n + a);
  }
  return m;
}

// Prism over a polygon (counter-clockwise in xy) with the given cap triangulation
// (counter-clockwise index triples into `polygon`), from z0 to z1.
inline TriangleMesh PrismWithCaps(const std::vector<Eigen::Vector2d>& polygon,
                                  const std::vector<Eigen::Vector3i>& cap, double z0, double z1) {
  TriangleMesh m;
  const int n = static_cast<int>(polygon.size());
  for (const auto& p : polygon) m.vertices.emplace_back(p.x(), p.y(), z0);
  for (const auto& p : polygon) m.vertices.emplace_back(p.x(), p.y(), z1);
  for (const auto& t : cap) {
    m.triangles.emplace_back(t[0], t[2], t[1]);              // bottom, facing -z
    m.triangles.emplace_back(n + t[0], n + t[1], n + t[2]);  // top, facing +z
  }
  for (int k = 0; k < n; ++k) {
    const int a = k, b = (k + 1) % n;
    m.triangles.emplace_back(a, b, n + b);
    m.triangles.emplace_back(a, n + b, n + a);
  }
  return m;
}

// A U: two w x 2w uprights joined by a w x w bottom block (outline 3w x 2w), height h.
// Volume 5 w^2 h; hull volume 6 w^2 h.
inline TriangleMesh UShape(double w, double h) {
  const std::vector<Eigen::Vector2d> outline = {
      {0, 0},         {w, 0},     {2 * w, 0}, {3 * w, 0}, {3 * w, 2 * w},
      {2 * w, 2 * w}, {2 * w, w}, {w, w},     {w, 2 * w}, {0, 2 * w}};
  const std::vector<Eigen::Vector3i> cap = {{0, 1, 7}, {0, 7, 8}, {0, 8, 9},   // left upright
                                            {1, 2, 6}, {1, 6, 7},              // bottom block
                                            {2, 3, 4}, {2, 4, 5}, {2, 5, 6}};  // right upright
  return PrismWithCaps(outline, cap, 0.0, h);
}

inline std::string Base64(const std::string& bytes) {
  static const char* table = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (size_t i = 0; i < bytes.size(); i += 3) {
    uint32_t chunk = uint32_t(uint8_t(bytes[i])) << 16;
    if (i + 1 < bytes.size()) chunk |= uint32_t(uint8_t(bytes[i + 1])) << 8;
    if (i + 2 < bytes.size()) chunk |= uint32_t(uint8_t(bytes[i + 2]));
    out += table[(chunk >> 18) & 63];
    out += table[(chunk >> 12) & 63];
    out += i + 1 < bytes.size() ? table[(chunk >> 6) & 63] : '=';
    out += i + 2 < bytes.size() ? table[chunk & 63] : '=';
  }
  return out;
}

// An L of three s x s x s cubes in xy (a 2s x 2s square minus one quarter), height s.
// Volume 3 s^3; its hull's volume 3.5 s^3. Polygon starts at the reflex corner.
inline TriangleMesh LShape(double s) {
  return Prism({{s, s}, {s, 2 * s}, {0, 2 * s}, {0, 0}, {2 * s, 0}, {2 * s, s}}, 0.0, s);
}

// UV sphere with `rings` x `segments` (2 * segments * (rings - 1) triangles), radius from
// `radius(theta, phi)`, closed (shared pole vertices).
template <typename RadiusFn>
TriangleMesh Sphere(int rings, int segments, RadiusFn radius, const Eigen::Vector3d& centre) {
  TriangleMesh m;
  const double pi = std::acos(-1.0);
  auto point = [&](double theta, double phi) {
    const double r = radius(theta, phi);
    return Eigen::Vector3d(centre + r * Eigen::Vector3d(std::sin(theta) * std::cos(phi),
                                                        std::sin(theta) * std::sin(phi),
                                                        std::cos(theta)));
  };
  m.vertices.push_back(point(0.0, 0.0));  // north pole
  for (int i = 1; i < rings; ++i) {
    for (int j = 0; j < segments; ++j) {
      m.vertices.push_back(point(pi * i / rings, 2 * pi * j / segments));
    }
  }
  m.vertices.push_back(point(pi, 0.0));  // south pole
  const int south = static_cast<int>(m.vertices.size()) - 1;
  auto ring_vertex = [&](int i, int j) { return 1 + (i - 1) * segments + (j % segments); };
  for (int j = 0; j < segments; ++j) {
    m.triangles.emplace_back(0, ring_vertex(1, j), ring_vertex(1, j + 1));
    m.triangles.emplace_back(south, ring_vertex(rings - 1, j + 1), ring_vertex(rings - 1, j));
  }
  for (int i = 1; i + 1 < rings; ++i) {
    for (int j = 0; j < segments; ++j) {
      const int a = ring_vertex(i, j), b = ring_vertex(i, j + 1);
      const int c = ring_vertex(i + 1, j), d = ring_vertex(i + 1, j + 1);
      m.triangles.emplace_back(a, c, d);
      m.triangles.emplace_back(a, d, b);
    }
  }
  return m;
}

// A bent, slightly noisy tube (a banana, ~16k faces): radius 20 mm, bent over 100 mm.
inline TriangleMesh Banana() {
  TriangleMesh m = Sphere(
      90, 90,
      [](double theta, double phi) {
        return 0.02 + 0.0003 * std::sin(40 * theta) * std::cos(17 * phi);
      },
      Eigen::Vector3d::Zero());
  for (auto& v : m.vertices) {
    const Eigen::Vector3d p(v.x(), v.y(), 5 * v.z());
    const double bend_radius = 0.12, angle = p.z() / bend_radius;
    v = Eigen::Vector3d((bend_radius + p.x()) * std::cos(angle) - bend_radius, p.y(),
                        (bend_radius + p.x()) * std::sin(angle));
  }
  return m;
}

// A scan-like blob (~16k faces): a noisy, dented ellipsoid around `centre` (the file origin is
// not at the object's centre), plus scan defects: duplicated faces, degenerate faces
// (repeated vertex, collinear), and fins that make a few non-manifold edges.
inline TriangleMesh ScannedBlob(const Eigen::Vector3d& centre, bool with_defects) {
  auto radius = [](double theta, double phi) {
    const double noise = 0.0008 * std::sin(37 * theta + 3 * phi) * std::cos(23 * phi) +
                         0.0005 * std::sin(61 * theta * phi);
    // Two dents (thumb-sized) and an elongation along x: semi-axes ~ 60 x 45 x 45 mm.
    const Eigen::Vector3d dir(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi),
                              std::cos(theta));
    const double ellipsoid =
        0.045 / std::sqrt(1.0 - (1.0 - std::pow(0.045 / 0.060, 2)) * dir.x() * dir.x());
    const double dent1 = 0.010 * std::exp(-(dir - Eigen::Vector3d(0, 0, 1)).squaredNorm() / 0.08);
    const double dent2 =
        0.006 * std::exp(-(dir - Eigen::Vector3d(0, 1, 0).normalized()).squaredNorm() / 0.05);
    return ellipsoid + noise - dent1 - dent2;
  };
  TriangleMesh m = Sphere(90, 90, radius, centre);
  if (!with_defects) return m;
  const int n = static_cast<int>(m.triangles.size());
  for (int k = 0; k < 40; ++k) m.triangles.push_back(m.triangles[(k * 397) % n]);  // duplicates
  for (int k = 0; k < 20; ++k) {
    const Eigen::Vector3i t = m.triangles[(k * 811) % n];
    m.triangles.emplace_back(t[0], t[1], t[1]);  // repeated vertex
    // Collinear: a new vertex at the midpoint of an edge.
    m.vertices.push_back(0.5 * (m.vertices[t[0]] + m.vertices[t[1]]));
    m.triangles.emplace_back(t[0], static_cast<int>(m.vertices.size()) - 1, t[1]);
  }
  for (int k = 0; k < 4; ++k) {
    // A small fin on an existing edge: that edge now has three faces.
    const Eigen::Vector3i t = m.triangles[(k * 1999 + 7) % n];
    const Eigen::Vector3d tip = 0.5 * (m.vertices[t[0]] + m.vertices[t[1]]) +
                                0.002 * (m.vertices[t[0]] - centre).normalized();
    m.vertices.push_back(tip);
    m.triangles.emplace_back(t[1], t[0], static_cast<int>(m.vertices.size()) - 1);
  }
  return m;
}

struct NamedPart {
  std::string name;
  TriangleMesh mesh;
};

inline void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

// OBJ with one `keyword name` block per part (keyword "o" or "g"); 1-based shared indices.
inline std::string WriteObj(const std::string& path, const std::vector<NamedPart>& parts,
                            const std::string& keyword = "o") {
  std::ostringstream s;
  s.precision(17);
  s << "# fixture\n";
  int base = 1;
  for (const auto& p : parts) {
    if (!p.name.empty()) s << keyword << " " << p.name << "\n";
    for (const auto& v : p.mesh.vertices)
      s << "v " << v.x() << " " << v.y() << " " << v.z() << "\n";
    for (const auto& t : p.mesh.triangles) {
      s << "f " << t[0] + base << " " << t[1] + base << " " << t[2] + base << "\n";
    }
    base += static_cast<int>(p.mesh.vertices.size());
  }
  WriteText(path, s.str());
  return path;
}

inline std::string WriteObj(const std::string& path, const TriangleMesh& mesh) {
  return WriteObj(path, {{"", mesh}});
}

inline Eigen::Vector3d FaceNormal(const TriangleMesh& m, const Eigen::Vector3i& t) {
  const Eigen::Vector3d n =
      (m.vertices[t[1]] - m.vertices[t[0]]).cross(m.vertices[t[2]] - m.vertices[t[0]]);
  return n.norm() > 0 ? Eigen::Vector3d(n.normalized()) : Eigen::Vector3d::UnitZ();
}

inline std::string WriteAsciiStl(const std::string& path, const TriangleMesh& m) {
  std::ostringstream s;
  s.precision(17);
  s << "solid fixture\n";
  for (const auto& t : m.triangles) {
    const Eigen::Vector3d n = FaceNormal(m, t);
    s << " facet normal " << n.x() << " " << n.y() << " " << n.z() << "\n  outer loop\n";
    for (int k = 0; k < 3; ++k) {
      const auto& v = m.vertices[t[k]];
      s << "   vertex " << v.x() << " " << v.y() << " " << v.z() << "\n";
    }
    s << "  endloop\n endfacet\n";
  }
  s << "endsolid fixture\n";
  WriteText(path, s.str());
  return path;
}

template <typename T>
void Append(std::string& out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  out.append(bytes, sizeof(T));
}

inline std::string WriteBinaryStl(const std::string& path, const TriangleMesh& m,
                                  uint32_t declared_facets = 0) {
  std::string out(80, ' ');
  out.replace(0, 14, "binary fixture");
  Append<uint32_t>(out, declared_facets ? declared_facets : uint32_t(m.triangles.size()));
  for (const auto& t : m.triangles) {
    const Eigen::Vector3d n = FaceNormal(m, t);
    for (int k = 0; k < 3; ++k) Append<float>(out, float(n[k]));
    for (int c = 0; c < 3; ++c) {
      for (int k = 0; k < 3; ++k) Append<float>(out, float(m.vertices[t[c]][k]));
    }
    Append<uint16_t>(out, 0);
  }
  WriteText(path, out);
  return path;
}

// PLY (ascii or binary_little_endian); `declared_faces` > 0 overrides the face count.
inline std::string WritePly(const std::string& path, const TriangleMesh& m, bool binary,
                            uint64_t declared_faces = 0) {
  std::ostringstream h;
  h << "ply\nformat " << (binary ? "binary_little_endian" : "ascii") << " 1.0\n"
    << "comment fixture\n"
    << "element vertex " << m.vertices.size() << "\n"
    << "property float x\nproperty float y\nproperty float z\n"
    << "element face " << (declared_faces ? declared_faces : m.triangles.size()) << "\n"
    << "property list uchar int vertex_indices\nend_header\n";
  std::string out = h.str();
  if (binary) {
    for (const auto& v : m.vertices) {
      for (int k = 0; k < 3; ++k) Append<float>(out, float(v[k]));
    }
    for (const auto& t : m.triangles) {
      Append<uint8_t>(out, 3);
      for (int k = 0; k < 3; ++k) Append<int32_t>(out, t[k]);
    }
  } else {
    std::ostringstream s;
    s.precision(9);
    for (const auto& v : m.vertices) s << v.x() << " " << v.y() << " " << v.z() << "\n";
    for (const auto& t : m.triangles) s << "3 " << t[0] << " " << t[1] << " " << t[2] << "\n";
    out += s.str();
  }
  WriteText(path, out);
  return path;
}

// Binary glTF 2.0 (or, with text_gltf, a .gltf with the buffer as a data URI) with one mesh
// per part, each on its own node with a translation.
// `declared_count` > 0 overrides every accessor's element count (a corrupt file).
inline std::string WriteGlb(const std::string& path, const std::vector<NamedPart>& parts,
                            const std::vector<Eigen::Vector3d>& node_translations,
                            uint64_t declared_count = 0, bool text_gltf = false) {
  std::string bin;
  std::ostringstream meshes, nodes, accessors, views;
  for (size_t p = 0; p < parts.size(); ++p) {
    const TriangleMesh& m = parts[p].mesh;
    const size_t position_offset = bin.size();
    Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e30f), hi = -lo;
    for (const auto& v : m.vertices) {
      for (int k = 0; k < 3; ++k) {
        Append<float>(bin, float(v[k]));
        lo[k] = std::min(lo[k], float(v[k]));
        hi[k] = std::max(hi[k], float(v[k]));
      }
    }
    const size_t index_offset = bin.size();
    for (const auto& t : m.triangles) {
      for (int k = 0; k < 3; ++k) Append<uint32_t>(bin, uint32_t(t[k]));
    }
    const size_t end = bin.size();
    const char* sep = p ? "," : "";
    views << sep << "{\"buffer\":0,\"byteOffset\":" << position_offset
          << ",\"byteLength\":" << index_offset - position_offset << "},"
          << "{\"buffer\":0,\"byteOffset\":" << index_offset
          << ",\"byteLength\":" << end - index_offset << "}";
    accessors << sep << "{\"bufferView\":" << 2 * p << ",\"componentType\":5126,\"count\":"
              << (declared_count ? declared_count : m.vertices.size())
              << ",\"type\":\"VEC3\",\"min\":[" << lo.x() << "," << lo.y() << "," << lo.z()
              << "],\"max\":[" << hi.x() << "," << hi.y() << "," << hi.z() << "]},"
              << "{\"bufferView\":" << 2 * p + 1 << ",\"componentType\":5125,\"count\":"
              << (declared_count ? declared_count : 3 * m.triangles.size())
              << ",\"type\":\"SCALAR\"}";
    meshes << sep << "{\"name\":\"" << parts[p].name
           << "\",\"primitives\":[{\"attributes\":{\"POSITION\":" << 2 * p
           << "},\"indices\":" << 2 * p + 1 << ",\"mode\":4}]}";
    const Eigen::Vector3d t =
        p < node_translations.size() ? node_translations[p] : Eigen::Vector3d::Zero();
    nodes << sep << "{\"name\":\"" << parts[p].name << "\",\"mesh\":" << p << ",\"translation\":["
          << t.x() << "," << t.y() << "," << t.z() << "]}";
  }
  std::ostringstream node_list;
  for (size_t p = 0; p < parts.size(); ++p) node_list << (p ? "," : "") << p;
  std::string json =
      "{\"asset\":{\"version\":\"2.0\"},\"scene\":0,\"scenes\":[{\"nodes\":[" + node_list.str() +
      "]}],\"nodes\":[" + nodes.str() + "],\"meshes\":[" + meshes.str() + "],\"accessors\":[" +
      accessors.str() + "],\"bufferViews\":[" + views.str() +
      "],\"buffers\":[{\"byteLength\":" + std::to_string(bin.size()) +
      (text_gltf ? ",\"uri\":\"data:application/octet-stream;base64," + Base64(bin) + "\""
                 : std::string()) +
      "}]}";
  if (text_gltf) {
    WriteText(path, json);
    return path;
  }
  while (json.size() % 4) json += ' ';
  while (bin.size() % 4) bin += '\0';
  std::string out;
  Append<uint32_t>(out, 0x46546C67u);  // "glTF"
  Append<uint32_t>(out, 2u);
  Append<uint32_t>(out, uint32_t(12 + 8 + json.size() + 8 + bin.size()));
  Append<uint32_t>(out, uint32_t(json.size()));
  Append<uint32_t>(out, 0x4E4F534Au);  // "JSON"
  out += json;
  Append<uint32_t>(out, uint32_t(bin.size()));
  Append<uint32_t>(out, 0x004E4942u);  // "BIN\0"
  out += bin;
  WriteText(path, out);
  return path;
}

}  // namespace fixtures
}  // namespace affordbench
