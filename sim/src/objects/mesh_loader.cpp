// LoadObjectMesh: assimp import (OBJ, STL, GLB/GLTF, OFF, ...) into surface parts, after
// cheap checks that stop corrupt headers from making assimp allocate for data that is absent.
// PLY goes through our own reader (ply_reader.cpp says why).
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <sys/stat.h>

#include <algorithm>
#include <assimp/Importer.hpp>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>

#include "affordbench/core/error.h"
#include "objects_internal.h"

namespace affordbench {
namespace {

using objects_internal::PartMesh;

std::string LowerExtension(const std::string& path) {
  const size_t dot = path.find_last_of('.');
  const size_t slash = path.find_last_of('/');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  std::string ext = path.substr(dot + 1);
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

std::string ReadPrefix(std::ifstream& in, size_t n) {
  std::string buffer(n, '\0');
  in.read(buffer.data(), static_cast<std::streamsize>(n));
  buffer.resize(static_cast<size_t>(in.gcount()));
  in.clear();
  in.seekg(0);
  return buffer;
}

// Binary STL: 80-byte header, uint32 facet count, 50 bytes per facet.
void CheckStlSize(const std::string& path, const std::string& prefix, uint64_t file_size) {
  const bool looks_ascii = prefix.compare(0, 5, "solid") == 0;
  if (file_size < 84) {
    if (!looks_ascii) {
      throw InputError(path, "", "too short for a binary STL (84-byte header) and not ASCII STL");
    }
    return;
  }
  uint32_t facets = 0;
  std::memcpy(&facets, prefix.data() + 80, 4);
  const uint64_t needed = 84 + 50ull * facets;
  if (needed == file_size) return;  // a consistent binary STL (even if it starts with "solid")
  if (looks_ascii) return;
  throw InputError(path, "header",
                   "binary STL declares " + std::to_string(facets) + " facets (" +
                       std::to_string(needed) + " bytes) but the file has " +
                       std::to_string(file_size) + " bytes (truncated or corrupt)");
}

// OFF: "OFF", then "n_vertices n_faces n_edges"; each vertex needs >= 6 characters, each
// triangle >= 8.
void CheckOffHeader(const std::string& path, const std::string& prefix, uint64_t file_size) {
  std::istringstream in(prefix);
  std::string magic;
  in >> magic;
  long double nv = 0, nf = 0;
  if (magic.size() >= 3 && magic.compare(magic.size() - 3, 3, "OFF") == 0 && (in >> nv >> nf)) {
    if (nv < 0 || nf < 0 || 6.0L * nv + 8.0L * nf > static_cast<long double>(file_size)) {
      throw InputError(path, "header",
                       "declares more vertices/faces than the file can hold (truncated or "
                       "corrupt)");
    }
  }
}

aiMatrix4x4 Accumulate(const aiMatrix4x4& parent, const aiNode* node) {
  return parent * node->mTransformation;
}

void CollectParts(const std::string& path, const aiScene* scene, const aiNode* node,
                  const aiMatrix4x4& X_parent, std::vector<PartMesh>& parts) {
  const aiMatrix4x4 X = Accumulate(X_parent, node);
  if (node->mNumMeshes > 0) {
    PartMesh part;
    part.name = node->mName.C_Str();
    for (unsigned m = 0; m < node->mNumMeshes; ++m) {
      const aiMesh* mesh = scene->mMeshes[node->mMeshes[m]];
      const int offset = static_cast<int>(part.mesh.vertices.size());
      for (unsigned v = 0; v < mesh->mNumVertices; ++v) {
        const aiVector3D& raw = mesh->mVertices[v];
        if (!std::isfinite(raw.x) || !std::isfinite(raw.y) || !std::isfinite(raw.z)) {
          throw InputError(path, "vertex " + std::to_string(v),
                           "coordinate is not finite (NaN/Inf); expected real numbers");
        }
        const aiVector3D p = X * raw;
        part.mesh.vertices.emplace_back(p.x, p.y, p.z);
      }
      for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
        const aiFace& face = mesh->mFaces[f];
        if (face.mNumIndices != 3) continue;  // points and lines carry no surface
        part.mesh.triangles.emplace_back(offset + int(face.mIndices[0]),
                                         offset + int(face.mIndices[1]),
                                         offset + int(face.mIndices[2]));
      }
      if (part.name.empty()) part.name = mesh->mName.C_Str();
    }
    // A mirroring node transform inverts the winding; OrientConsistently fixes the sign later.
    parts.push_back(std::move(part));
  }
  for (unsigned c = 0; c < node->mNumChildren; ++c) {
    CollectParts(path, scene, node->mChildren[c], X, parts);
  }
}

}  // namespace

ObjectAsset LoadObjectMesh(const std::string& path, const ObjectLoadOptions& options) {
  // "decompose" is the former name of "auto" (both decompose every part until it fits).
  const std::string mode = options.decomposition == "decompose" ? "auto" : options.decomposition;
  if (mode != "auto" && mode != "hull" && mode != "parts") {
    throw InputError(path, "decomposition",
                     "unknown mode '" + mode + "'; expected auto, hull or parts");
  }
  if (!(options.scale > 0.0) || !std::isfinite(options.scale)) {
    std::ostringstream s;
    s << options.scale;
    throw InputError(path, "scale", "expected a positive finite number, got " + s.str());
  }
  struct stat info {};
  if (stat(path.c_str(), &info) != 0) {
    throw InputError(path, "", std::string("cannot open the mesh file: ") + std::strerror(errno));
  }
  if (!S_ISREG(info.st_mode)) {
    throw InputError(path, "", "not a regular file; expected a mesh file");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw InputError(path, "", "cannot read the mesh file (permissions?)");
  }
  const uint64_t file_size = static_cast<uint64_t>(info.st_size);
  if (file_size == 0) throw InputError(path, "", "the file is empty");
  const std::string prefix = ReadPrefix(in, 64 * 1024);
  in.close();

  const std::string ext = LowerExtension(path);
  if (ext == "ply") {
    return objects_internal::BuildAsset(path, objects_internal::ReadPly(path), options, mode,
                                        false);
  }
  if (ext == "stl") CheckStlSize(path, prefix, file_size);
  if (ext == "off") CheckOffHeader(path, prefix, file_size);

  Assimp::Importer importer;
  importer.SetPropertyInteger(AI_CONFIG_PP_RVC_FLAGS,
                              aiComponent_NORMALS | aiComponent_TANGENTS_AND_BITANGENTS |
                                  aiComponent_COLORS | aiComponent_TEXCOORDS |
                                  aiComponent_BONEWEIGHTS | aiComponent_ANIMATIONS |
                                  aiComponent_TEXTURES | aiComponent_LIGHTS | aiComponent_CAMERAS);
  importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE,
                              aiPrimitiveType_POINT | aiPrimitiveType_LINE);
  importer.SetPropertyBool(AI_CONFIG_PP_FD_REMOVE, true);
  // assimp's area test uses an absolute epsilon (file units); ours is relative (CleanMesh).
  importer.SetPropertyBool(AI_CONFIG_PP_FD_CHECKAREA, false);
  const unsigned flags = aiProcess_Triangulate | aiProcess_RemoveComponent |
                         aiProcess_JoinIdenticalVertices | aiProcess_FindDegenerates |
                         aiProcess_SortByPType | aiProcess_ValidateDataStructure;
  const aiScene* scene = importer.ReadFile(path, flags);
  if (scene == nullptr) {
    std::string error = importer.GetErrorString();
    // assimp quotes the rest of the file in some parse errors: keep messages one line long.
    for (char& c : error) {
      if (c == '\n' || c == '\r') c = ' ';
    }
    if (error.size() > 160) error = error.substr(0, 157) + "...";
    if (error.find("no faces") != std::string::npos ||
        error.find("No meshes remaining") != std::string::npos) {
      throw InputError(path, "", "the mesh is empty (no triangles; points or lines only)");
    }
    throw InputError(path, "", "cannot read as a mesh (unsupported or corrupt format): " + error);
  }
  if ((scene->mFlags & AI_SCENE_FLAGS_INCOMPLETE) != 0 || scene->mRootNode == nullptr) {
    throw InputError(path, "", "the file holds no complete mesh (incomplete scene)");
  }
  std::vector<PartMesh> parts;
  CollectParts(path, scene, scene->mRootNode, aiMatrix4x4(), parts);
  if (parts.empty()) {
    throw InputError(path, "", "the mesh is empty (no triangles); expected a closed surface");
  }
  return objects_internal::BuildAsset(path, std::move(parts), options, mode, false);
}

}  // namespace affordbench
