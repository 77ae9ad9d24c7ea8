// manifest.json and <id>.grasps.json (layout and rationale: core/README.md). nlohmann/json is
// header-only, so core still links Eigen only.
#include "affordbench/core/dataset.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <set>

#include "affordbench/core/error.h"
#include "affordbench/core/files.h"

namespace affordbench {
namespace {

using nlohmann::json;

json ParseJsonFile(const std::string& path) {
  const std::string text = ReadFileOrThrow(path);
  try {
    return json::parse(text);
  } catch (const json::exception& e) {  // parse_error, and out_of_range for 1e400
    throw InputError(path, "", std::string("invalid JSON: ") + e.what());
  }
}

const json& Field(const std::string& path, const json& object, const std::string& key,
                  json::value_t type, const std::string& where) {
  const std::string name = where.empty() ? key : where + "." + key;
  if (!object.is_object() || !object.contains(key)) {
    throw InputError(path, name, "missing");
  }
  const json& value = object.at(key);
  const bool ok =
      type == json::value_t::number_integer
          ? value.is_number_integer()
          : (type == json::value_t::number_float ? value.is_number() : value.type() == type);
  if (!ok) throw InputError(path, name, std::string("has the wrong type ") + value.type_name());
  return value;
}

std::string StringField(const std::string& path, const json& o, const std::string& key,
                        const std::string& where) {
  return Field(path, o, key, json::value_t::string, where).get<std::string>();
}

bool SafeRelativePath(const std::string& p) {
  return !p.empty() && p.front() != '/' && p.find("..") == std::string::npos;
}

json ContactsToJson(const std::vector<PadContact>& contacts) {
  json out = json::array();
  for (const auto& c : contacts) {
    out.push_back(
        {c.pad, c.p_O.x(), c.p_O.y(), c.p_O.z(), c.n_O.x(), c.n_O.y(), c.n_O.z(), c.impulse});
  }
  return out;
}

std::vector<PadContact> ContactsFromJson(const std::string& path, const json& array,
                                         const std::string& where) {
  if (!array.is_array()) throw InputError(path, where, "expected an array of contacts");
  std::vector<PadContact> contacts;
  for (size_t i = 0; i < array.size(); ++i) {
    const json& c = array[i];
    if (!c.is_array() || c.size() != 8 || !c[0].is_number_integer()) {
      throw InputError(path, where + "[" + std::to_string(i) + "]",
                       "expected [pad, px, py, pz, nx, ny, nz, impulse]");
    }
    PadContact r;
    r.pad = c[0].get<int>();
    for (int k = 1; k < 8; ++k) {
      if (!c[k].is_number()) {
        throw InputError(path, where + "[" + std::to_string(i) + "]", "non-numeric value");
      }
    }
    r.p_O = Eigen::Vector3d(c[1].get<double>(), c[2].get<double>(), c[3].get<double>());
    r.n_O = Eigen::Vector3d(c[4].get<double>(), c[5].get<double>(), c[6].get<double>());
    r.impulse = c[7].get<double>();
    contacts.push_back(r);
  }
  return contacts;
}

}  // namespace

void WriteObjectGrasps(const std::string& path, const ObjectGrasps& grasps) {
  json j;
  j["format"] = kGraspsFormat;
  j["version"] = kGraspsFormatVersion;
  j["object"] = grasps.object_id;
  j["category"] = grasps.category;
  j["protocol"] = grasps.protocol;
  j["pose_convention"] = "X_OG [qx,qy,qz,qw,tx,ty,tz], quaternion scalar-last, metres";
  j["contact_convention"] = "[pad (0 = -x, 1 = +x of G), p_O xyz, n_O xyz (into object), impulse]";
  json candidates = json::array();
  for (const auto& c : grasps.candidates) {
    json record = {{"pose", c.pose},
                   {"outcome", c.outcome},
                   {"contacts_after_close", ContactsToJson(c.contacts_after_close)},
                   {"contacts_final", ContactsToJson(c.contacts_final)}};
    if (c.perturbed) record["perturbed"] = true;
    candidates.push_back(std::move(record));
  }
  j["candidates"] = std::move(candidates);
  json affordances = json::object();
  for (const auto& [text, indices] : grasps.affordance_poses) {
    for (int i : indices) {
      if (i < 0 || i >= static_cast<int>(grasps.candidates.size())) {
        throw InputError(path, "affordances." + text, "pose index out of range");
      }
    }
    affordances[text] = indices;
  }
  j["affordances"] = std::move(affordances);
  WriteFileAtomic(path, j.dump(1) + "\n");
}

ObjectGrasps ReadObjectGrasps(const std::string& path) {
  const json j = ParseJsonFile(path);
  if (!j.is_object()) throw InputError(path, "", "expected a JSON object");
  if (StringField(path, j, "format", "") != kGraspsFormat) {
    throw InputError(path, "format", std::string("expected '") + kGraspsFormat + "'");
  }
  const int version = Field(path, j, "version", json::value_t::number_integer, "").get<int>();
  if (version < 1 || version > kGraspsFormatVersion) {
    throw InputError(path, "version",
                     "unsupported version " + std::to_string(version) + "; this build reads 1 to " +
                         std::to_string(kGraspsFormatVersion));
  }
  ObjectGrasps g;
  g.object_id = StringField(path, j, "object", "");
  g.category = StringField(path, j, "category", "");
  g.protocol = StringField(path, j, "protocol", "");
  const json& candidates = Field(path, j, "candidates", json::value_t::array, "");
  g.candidates.reserve(candidates.size());
  for (size_t i = 0; i < candidates.size(); ++i) {
    const std::string where = "candidates[" + std::to_string(i) + "]";
    const json& c = candidates[i];
    GraspCandidateRecord r;
    const json& pose = Field(path, c, "pose", json::value_t::array, where);
    if (pose.size() != 7) throw InputError(path, where + ".pose", "expected 7 numbers");
    for (int k = 0; k < 7; ++k) {
      if (!pose[k].is_number()) throw InputError(path, where + ".pose", "non-numeric value");
      r.pose[k] = pose[k].get<double>();
      if (!std::isfinite(r.pose[k])) {
        throw InputError(path, where + ".pose", "non-finite value (NaN or Inf)");
      }
    }
    // Stored poses are unit quaternions (written by XyzwXyzFromPose); anything else is damage.
    const double q_norm = std::sqrt(r.pose[0] * r.pose[0] + r.pose[1] * r.pose[1] +
                                    r.pose[2] * r.pose[2] + r.pose[3] * r.pose[3]);
    if (std::abs(q_norm - 1.0) > 1e-3) {
      throw InputError(
          path, where + ".pose",
          "expected a unit quaternion [qx,qy,qz,qw] first, got norm " + std::to_string(q_norm));
    }
    r.outcome = StringField(path, c, "outcome", where);
    if (c.contains("perturbed")) {
      if (!c["perturbed"].is_boolean()) {
        throw InputError(path, where + ".perturbed", "expected true or false");
      }
      r.perturbed = c["perturbed"].get<bool>();
    }
    r.contacts_after_close =
        ContactsFromJson(path, Field(path, c, "contacts_after_close", json::value_t::array, where),
                         where + ".contacts_after_close");
    r.contacts_final =
        ContactsFromJson(path, Field(path, c, "contacts_final", json::value_t::array, where),
                         where + ".contacts_final");
    g.candidates.push_back(std::move(r));
  }
  const json& affordances = Field(path, j, "affordances", json::value_t::object, "");
  for (const auto& [text, indices] : affordances.items()) {
    if (!indices.is_array()) throw InputError(path, "affordances." + text, "expected an array");
    std::vector<int>& out = g.affordance_poses[text];
    for (const json& index : indices) {
      if (!index.is_number_integer() || index.get<long long>() < 0 ||
          index.get<long long>() >= static_cast<long long>(g.candidates.size())) {
        throw InputError(
            path, "affordances." + text,
            "expected candidate indices in [0, " + std::to_string(g.candidates.size()) + ")");
      }
      out.push_back(index.get<int>());
    }
  }
  return g;
}

void WriteDatasetManifest(const DatasetManifest& manifest) {
  const std::string path = manifest.dir + "/manifest.json";
  json j;
  j["format"] = kDatasetFormat;
  j["version"] = kDatasetFormatVersion;  // the fields below are version 3's
  j["gripper"] = manifest.gripper;
  j["seed"] = manifest.seed;
  j["source"] = manifest.source;
  j["points_per_cloud"] = manifest.points_per_cloud;
  j["affordances"] = manifest.affordances;
  j["heldout_phrasings"] = manifest.heldout_phrasings;
  j["heldout_categories"] = manifest.heldout_categories;
  json objects = json::array();
  for (const auto& o : manifest.objects) {
    if (o.origin.kind != "procedural" && o.origin.kind != "mesh" &&
        o.origin.kind != "3dap-import") {
      throw InputError(path, "objects." + o.id + ".origin.kind",
                       "'" + o.origin.kind + "' (version 3 records every object's origin)");
    }
    json origin = {{"kind", o.origin.kind}};
    if (o.origin.kind == "procedural") {
      origin["generator"] = o.origin.generator;
      origin["seed"] = o.origin.seed;
    } else if (o.origin.kind == "mesh") {
      origin["path"] = o.origin.path;
      origin["content_hash"] = o.origin.content_hash;
      origin["hash_algorithm"] = o.origin.hash_algorithm;
      origin["parts_rule"] = o.origin.parts_rule;
    } else if (!o.origin.path.empty()) {
      origin["path"] = o.origin.path;
    }
    if (!o.origin.defects.empty()) origin["defects"] = o.origin.defects;
    if (!o.origin.rotated_from.empty()) {
      origin["rotated_from"] = o.origin.rotated_from;
      origin["rotation_xyzw"] = o.origin.rotation_xyzw;
    }
    if (!o.origin.view_of.empty()) {
      origin["view_of"] = o.origin.view_of;
      origin["view_X_OC"] = o.origin.view_X_OC;
      origin["view_seen_points"] = o.origin.view_seen_points;
    }
    objects.push_back({{"id", o.id},
                       {"category", o.category},
                       {"split", o.split},
                       {"cloud", o.cloud_file},
                       {"grasps", o.grasps_file},
                       {"origin", std::move(origin)}});
  }
  j["objects"] = std::move(objects);
  WriteFileAtomic(path, j.dump(1) + "\n");
}

DatasetManifest LoadDatasetManifest(const std::string& dir) {
  const std::string path = dir + "/manifest.json";
  const json j = ParseJsonFile(path);
  if (!j.is_object()) throw InputError(path, "", "expected a JSON object");
  if (StringField(path, j, "format", "") != kDatasetFormat) {
    throw InputError(path, "format", std::string("expected '") + kDatasetFormat + "'");
  }
  DatasetManifest m;
  m.dir = dir;
  m.version = Field(path, j, "version", json::value_t::number_integer, "").get<int>();
  if (m.version < 1 || m.version > kDatasetFormatVersion) {
    throw InputError(path, "version",
                     "unsupported version " + std::to_string(m.version) +
                         "; this build reads 1 to " + std::to_string(kDatasetFormatVersion));
  }
  const json& seed = Field(path, j, "seed", json::value_t::number_integer, "");
  m.seed = seed.get<uint64_t>();
  m.source = StringField(path, j, "source", "");
  if (m.version >= 2) {
    m.gripper = StringField(path, j, "gripper", "");
    if (m.gripper != kGripperRobotiq2f85 && m.gripper != kGripperFrankaHand) {
      throw InputError(
          path, "gripper",
          "'" + m.gripper + "'; expected " + kGripperRobotiq2f85 + " or " + kGripperFrankaHand);
    }
  } else {
    m.gripper = m.source == "3dap-import" ? kGripperFrankaHand : kGripperRobotiq2f85;
  }
  m.points_per_cloud =
      Field(path, j, "points_per_cloud", json::value_t::number_integer, "").get<int>();
  for (const json& a : Field(path, j, "affordances", json::value_t::array, "")) {
    if (!a.is_string()) throw InputError(path, "affordances", "expected strings");
    m.affordances.push_back(a.get<std::string>());
  }
  for (const auto& [text, list] :
       Field(path, j, "heldout_phrasings", json::value_t::object, "").items()) {
    if (!list.is_array()) throw InputError(path, "heldout_phrasings." + text, "expected array");
    for (const json& p : list) {
      if (!p.is_string()) throw InputError(path, "heldout_phrasings." + text, "expected strings");
      m.heldout_phrasings[text].push_back(p.get<std::string>());
    }
  }
  for (const json& c : Field(path, j, "heldout_categories", json::value_t::array, "")) {
    if (!c.is_string()) throw InputError(path, "heldout_categories", "expected strings");
    m.heldout_categories.push_back(c.get<std::string>());
  }
  static const std::set<std::string> kSplits = {"train", "val", "test", "heldout_category"};
  std::set<std::string> ids;
  const json& objects = Field(path, j, "objects", json::value_t::array, "");
  for (size_t i = 0; i < objects.size(); ++i) {
    const std::string where = "objects[" + std::to_string(i) + "]";
    DatasetObjectEntry e;
    e.id = StringField(path, objects[i], "id", where);
    e.category = StringField(path, objects[i], "category", where);
    e.split = StringField(path, objects[i], "split", where);
    e.cloud_file = StringField(path, objects[i], "cloud", where);
    e.grasps_file = StringField(path, objects[i], "grasps", where);
    if (!kSplits.count(e.split)) {
      throw InputError(path, where + ".split",
                       "'" + e.split + "'; expected train, val, test or heldout_category");
    }
    if (!SafeRelativePath(e.cloud_file) || !SafeRelativePath(e.grasps_file)) {
      throw InputError(path, where, "file paths must be relative to the dataset folder");
    }
    if (!ids.insert(e.id).second) throw InputError(path, where + ".id", "duplicate " + e.id);
    if (m.version >= 3) {
      const std::string w = where + ".origin";
      const json& origin = Field(path, objects[i], "origin", json::value_t::object, where);
      e.origin.kind = StringField(path, origin, "kind", w);
      if (e.origin.kind == "procedural") {
        e.origin.generator = StringField(path, origin, "generator", w);
        e.origin.seed =
            Field(path, origin, "seed", json::value_t::number_integer, w).get<uint64_t>();
      } else if (e.origin.kind == "mesh") {
        e.origin.path = StringField(path, origin, "path", w);
        e.origin.content_hash = StringField(path, origin, "content_hash", w);
        e.origin.hash_algorithm = StringField(path, origin, "hash_algorithm", w);
        e.origin.parts_rule = StringField(path, origin, "parts_rule", w);
      } else if (e.origin.kind == "3dap-import") {
        if (origin.contains("path")) e.origin.path = StringField(path, origin, "path", w);
      } else {
        throw InputError(path, w + ".kind",
                         "'" + e.origin.kind + "'; expected procedural, mesh or 3dap-import");
      }
      if (origin.contains("defects")) e.origin.defects = StringField(path, origin, "defects", w);
      if (origin.contains("rotated_from")) {
        e.origin.rotated_from = StringField(path, origin, "rotated_from", w);
        const json& q = Field(path, origin, "rotation_xyzw", json::value_t::array, w);
        double norm = 0;
        for (size_t k = 0; k < q.size() && k < 4; ++k) {
          if (q[k].is_number()) e.origin.rotation_xyzw[k] = q[k].get<double>();
          norm += e.origin.rotation_xyzw[k] * e.origin.rotation_xyzw[k];
        }
        if (q.size() != 4 ||
            !std::all_of(q.begin(), q.end(), [](const json& v) { return v.is_number(); }) ||
            std::abs(std::sqrt(norm) - 1.0) > 1e-6) {
          throw InputError(path, w + ".rotation_xyzw", "expected a unit quaternion [qx,qy,qz,qw]");
        }
      }
      if (origin.contains("view_of")) {
        e.origin.view_of = StringField(path, origin, "view_of", w);
        const json& x = Field(path, origin, "view_X_OC", json::value_t::array, w);
        if (x.size() != 7 ||
            !std::all_of(x.begin(), x.end(), [](const json& v) { return v.is_number(); })) {
          throw InputError(path, w + ".view_X_OC", "expected [qx,qy,qz,qw,tx,ty,tz] (7 numbers)");
        }
        for (size_t k = 0; k < 7; ++k) e.origin.view_X_OC[k] = x[k].get<double>();
        const json& seen =
            Field(path, origin, "view_seen_points", json::value_t::number_integer, w);
        e.origin.view_seen_points = seen.get<int64_t>();
        if (e.origin.view_seen_points < 1) {
          throw InputError(path, w + ".view_seen_points", "expected a count >= 1");
        }
      }
    }
    m.objects.push_back(e);
  }
  return m;
}

void RequireRobotiq2f85Poses(const DatasetManifest& manifest) {
  if (manifest.gripper == kGripperRobotiq2f85) return;
  throw InputError(manifest.dir + "/manifest.json", "gripper",
                   "the poses are for the " + manifest.gripper +
                       ", but AffordBench executes poses with the robotiq-2f85 (its base would "
                       "sit 26.9 mm off); re-import the 3DAP pickle without --keep-franka-poses");
}

std::vector<DatasetSample> LoadDatasetSplit(const DatasetManifest& manifest,
                                            const std::string& split) {
  if (split != "all" && split != "train" && split != "val" && split != "test" &&
      split != "heldout_category") {
    throw InputError("split", "",
                     "'" + split + "'; expected train, val, test, heldout_category or all");
  }
  std::vector<DatasetSample> samples;
  for (const auto& entry : manifest.objects) {
    if (split != "all" && entry.split != split) continue;
    DatasetSample s;
    s.entry = entry;
    s.cloud = ReadCloudPly(manifest.dir + "/" + entry.cloud_file);
    const ObjectGrasps grasps = ReadObjectGrasps(manifest.dir + "/" + entry.grasps_file);
    for (const auto& [text, indices] : grasps.affordance_poses) {
      std::vector<Pose7>& poses = s.poses[text];
      for (int i : indices) poses.push_back(grasps.candidates[i].pose);
    }
    s.candidate_poses.reserve(grasps.candidates.size());
    for (const GraspCandidateRecord& c : grasps.candidates) s.candidate_poses.push_back(c.pose);
    s.candidate_served = grasps.affordance_poses;
    samples.push_back(std::move(s));
  }
  return samples;
}

void SetObjectFiles(DatasetObjectEntry& entry) {
  entry.cloud_file = "objects/" + entry.id + ".ply";
  entry.grasps_file = "objects/" + entry.id + ".grasps.json";
}

}  // namespace affordbench
