// 3DAP pickle -> AffordBench dataset (see import_3dap.h). Everything is read and validated in
// memory first; only then is anything written, into a temporary folder that is renamed into
// place at the end.
#include "affordbench/sim/import_3dap.h"

#include <unistd.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <system_error>

#include "affordbench/core/cloud.h"
#include "affordbench/core/dataset.h"
#include "affordbench/core/error.h"
#include "affordbench/core/files.h"
#include "affordbench/core/pose.h"
#include "affordbench/core/progress.h"
#include "affordbench/core/random.h"
#include "pickle.h"

namespace affordbench {
namespace {

namespace fs = std::filesystem;
using pickle::Kind;
using pickle::Value;

// 3DAP words that name a function of a part rather than a grasp (docs/design.md §5, the
// two-region model). Everything else (grasp, wrap grasp, lift, openable, grasp to ...)
// is a grasp-type word.
const std::set<std::string> kFunctionWords = {"contain",  "cut",    "stab", "pour",
                                              "pourable", "listen", "wear", "display",
                                              "support",  "pound",  "sit",  "lay"};

// A rectangular block of numbers from an ndarray or (nested) Python lists/tuples.
struct Numeric {
  std::vector<int64_t> shape;
  std::vector<double> values;  // C order
};

class Importer {
 public:
  Importer(const std::string& pkl, const Import3dapOptions& options)
      : pkl_(pkl), options_(options) {}

  [[noreturn]] void Fail(const std::string& field, const std::string& problem) const {
    throw InputError(pkl_, field, problem);
  }

  Numeric ToNumeric(const Value& v, const std::string& field) const {
    Numeric out;
    if (v.Is(Kind::kNdarray)) {
      const pickle::NdArray& a = v.array();
      out.shape = a.shape;
      out.values.resize(static_cast<size_t>(a.numel()));
      for (size_t i = 0; i < out.values.size(); ++i) out.values[i] = a.At(i);
      return out;
    }
    if (v.IsNumber()) {
      out.values.push_back(v.number());
      return out;
    }
    if (!v.IsSequence()) Fail(field, "expected numbers or an array, got " + v.Describe());
    out.shape.push_back(static_cast<int64_t>(v.items().size()));
    std::vector<int64_t> inner;
    for (size_t i = 0; i < v.items().size(); ++i) {
      Numeric item = ToNumeric(*v.items()[i], field);  // depth bounded by the parser
      if (i == 0) {
        inner = item.shape;
      } else if (item.shape != inner) {
        Fail(field, "ragged nested list: element " + std::to_string(i) +
                        " has a different shape from element 0");
      }
      out.values.insert(out.values.end(), item.values.begin(), item.values.end());
    }
    out.shape.insert(out.shape.end(), inner.begin(), inner.end());
    return out;
  }

  static std::string ShapeText(const std::vector<int64_t>& shape) {
    std::string s = "(";
    for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
    return s + (shape.size() == 1 ? ",)" : ")");
  }

  static std::string Text(const Value& v) { return v.text(); }

  // Untrusted text, made safe for a one-line message.
  static std::string Printable(const std::string& text) {
    std::string out;
    for (char c : text.substr(0, 60)) {
      out += (static_cast<unsigned char>(c) >= 0x20 && c != 0x7f) ? c : '?';
    }
    return text.size() > 60 ? out + "..." : out;
  }

  const Value& Require(const Value& dict, const char* key, const std::string& where) const {
    const Value* v = dict.Find(key);
    if (!v) {
      Fail(where, std::string("missing key '") + key +
                      "' (3DAP entries have shape_id, "
                      "semantic class, affordance, full_shape, pose)");
    }
    return *v;
  }

  struct Parsed {
    std::string original_id;
    std::string original_category;
    LabelledCloud cloud;
    ObjectGrasps grasps;
  };

  Pose7 PoseFromMatrix(const double* m, const std::string& field) const {
    for (int k = 0; k < 16; ++k) {
      if (!std::isfinite(m[k])) Fail(field, "non-finite value in the 4x4 matrix");
    }
    const double tol = options_.rotation_tolerance;
    const double bottom[4] = {m[12], m[13], m[14], m[15] - 1.0};
    for (double b : bottom) {
      if (std::abs(b) > tol) {
        Fail(field, "last row of the 4x4 matrix must be (0, 0, 0, 1)");
      }
    }
    Eigen::Matrix3d R;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) R(r, c) = m[4 * r + c];
    }
    const double orth = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    const double det = R.determinant();
    if (orth > tol || std::abs(det - 1.0) > tol) {
      char buf[200];
      std::snprintf(buf, sizeof(buf),
                    "rotation is not a proper rotation matrix (max |R^T R - I| = %.3g, det R = "
                    "%.6g; tolerance %.3g)",
                    orth, det, tol);
      Fail(field, buf);
    }
    Eigen::Quaterniond q(R);
    q.normalize();
    Eigen::Isometry3d X_OG = Eigen::Isometry3d::Identity();
    X_OG.linear() = q.toRotationMatrix();
    X_OG.translation() = Eigen::Vector3d(m[3], m[7], m[11]);
    return XyzwXyzFromPose(options_.keep_franka_poses ? X_OG : FrankaToRobotiq2f85(X_OG));
  }

  Parsed ParseEntry(const Value& entry, size_t index) {
    std::string where = "[" + std::to_string(index) + "]";
    if (!entry.Is(Kind::kDict)) Fail(where, "expected a dict, got " + entry.Describe());
    Parsed p;

    const Value& id = Require(entry, "shape_id", where);
    if (id.IsStringLike()) {
      p.original_id = Text(id);
    } else if (id.Is(Kind::kInt)) {
      p.original_id = std::to_string(id.int_value());
    } else {
      Fail(where + ".shape_id", "expected a str, got " + id.Describe());
    }
    where += " shape_id '" + Printable(p.original_id) + "'";

    const Value& category = Require(entry, "semantic class", where);
    if (!category.IsStringLike() || Text(category).empty()) {
      Fail(where + ".semantic class", "expected a non-empty str, got " + category.Describe());
    }
    p.original_category = Text(category);

    const Value& affordance_list = Require(entry, "affordance", where);
    if (!affordance_list.IsSequence()) {
      Fail(where + ".affordance", "expected a list of str, got " + affordance_list.Describe());
    }
    std::vector<std::string> originals;
    std::map<std::string, std::string> text_of;  // normalised -> original, for duplicates
    for (const Value* a : affordance_list.items()) {
      if (!a->IsStringLike()) Fail(where + ".affordance", "expected str, got " + a->Describe());
      const std::string original = Text(*a);
      const std::string text = NormaliseAffordanceText(original);
      if (text.empty()) Fail(where + ".affordance", "empty affordance text");
      auto [it, inserted] = text_of.emplace(text, original);
      if (!inserted) {
        if (it->second == original) continue;  // listed twice
        Fail(where + ".affordance",
             "'" + it->second + "' and '" + original + "' both normalise to '" + text + "'");
      }
      originals.push_back(original);
      if (text != original) report_.renamed_affordances[original] = text;
    }

    const Value& full_shape = Require(entry, "full_shape", where);
    if (!full_shape.Is(Kind::kDict)) {
      Fail(where + ".full_shape", "expected a dict, got " + full_shape.Describe());
    }
    const std::string coord_field = where + ".full_shape.coordinate";
    const Numeric coords =
        ToNumeric(Require(full_shape, "coordinate", where + ".full_shape"), coord_field);
    if (coords.shape.size() != 2 || coords.shape[1] != 3 || coords.shape[0] < 1) {
      Fail(coord_field, "expected an (N, 3) array, got shape " + ShapeText(coords.shape));
    }
    const size_t n = static_cast<size_t>(coords.shape[0]);
    p.cloud.points.resize(n);
    for (size_t i = 0; i < n; ++i) {
      for (int k = 0; k < 3; ++k) {
        const double x = coords.values[3 * i + static_cast<size_t>(k)];
        if (!std::isfinite(x)) {
          Fail(coord_field, "non-finite coordinate at point " + std::to_string(i));
        }
        p.cloud.points[i][k] = static_cast<float>(x);
      }
    }

    const Value& labels = Require(full_shape, "label", where + ".full_shape");
    if (!labels.Is(Kind::kDict)) {
      Fail(where + ".full_shape.label", "expected a dict, got " + labels.Describe());
    }
    for (const std::string& original : originals) {
      const std::string field = where + ".full_shape.label['" + original + "']";
      const Value* label = labels.Find(original);
      if (!label) Fail(field, "missing: every listed affordance needs a per-point label");
      const Numeric values = ToNumeric(*label, field);
      const bool shape_ok =
          (values.shape.size() == 1 && values.shape[0] == static_cast<int64_t>(n)) ||
          (values.shape.size() == 2 && values.shape[0] == static_cast<int64_t>(n) &&
           values.shape[1] == 1);
      if (!shape_ok) {
        Fail(field, "expected shape (" + std::to_string(n) + ",) or (" + std::to_string(n) +
                        ", 1) to match the coordinates, got " + ShapeText(values.shape));
      }
      AffordanceLabels a;
      a.text = NormaliseAffordanceText(original);
      a.grasp_type = kFunctionWords.count(a.text) == 0;
      a.region.resize(n);
      size_t fractional = 0, first_fractional = 0;
      for (size_t i = 0; i < n; ++i) {
        const double v = values.values[i];
        if (v == 0.0 || v == 1.0) {
          a.region[i] = static_cast<uint8_t>(v);
          continue;
        }
        if (!std::isfinite(v)) Fail(field, "non-finite label at point " + std::to_string(i));
        if (fractional++ == 0) first_fractional = i;
        a.region[i] = options_.binarize_threshold >= 0 && v >= options_.binarize_threshold;
      }
      if (fractional > 0) {
        if (options_.binarize_threshold < 0) {
          char buf[64];
          std::snprintf(buf, sizeof(buf), "%g", values.values[first_fractional]);
          Fail(field, std::to_string(fractional) + " of " + std::to_string(n) +
                          " labels are neither 0 nor 1 (first: " + buf + " at point " +
                          std::to_string(first_fractional) +
                          "); 3DAPNet compares labels with exactly 0 and 1. Binarise them "
                          "(--binarize-threshold T) or fix the file");
        }
        report_.binarised_labels += static_cast<int64_t>(fractional);
      }
      // 3DAP stores one region per text; the grasp region (where the pads belong) is not in the
      // release, so it is the region itself.
      a.grasp_region = a.region;
      p.cloud.affordances.push_back(std::move(a));
    }
    for (const auto& [key, value] : labels.dict_items()) {
      if (key->IsStringLike() && !text_of.count(NormaliseAffordanceText(Text(*key)))) {
        notes_ignored_labels_.insert(Text(*key));
      }
    }

    const Value& pose_dict = Require(entry, "pose", where);
    if (!pose_dict.Is(Kind::kDict)) {
      Fail(where + ".pose", "expected a dict, got " + pose_dict.Describe());
    }
    p.grasps.protocol = "none";
    for (const std::string& original : originals) {
      const std::string text = NormaliseAffordanceText(original);
      const std::string field = where + ".pose['" + original + "']";
      const Value* poses = pose_dict.Find(original);
      std::vector<int>& indices = p.grasps.affordance_poses[text];
      if (!poses) {
        ++missing_pose_lists_;
        continue;
      }
      const Numeric m = ToNumeric(*poses, field);
      size_t count = 0;
      if (m.shape == std::vector<int64_t>{4, 4}) {
        count = 1;
      } else if (m.shape.size() == 3 && m.shape[1] == 4 && m.shape[2] == 4) {
        count = static_cast<size_t>(m.shape[0]);
      } else if (m.shape == std::vector<int64_t>{0}) {
        count = 0;
      } else {
        Fail(field, "expected a list of 4x4 matrices or a (K, 4, 4) array, got shape " +
                        ShapeText(m.shape));
      }
      for (size_t k = 0; k < count; ++k) {
        GraspCandidateRecord record;
        record.pose = PoseFromMatrix(&m.values[16 * k], field + "[" + std::to_string(k) + "]");
        record.outcome = "imported";
        indices.push_back(static_cast<int>(p.grasps.candidates.size()));
        p.grasps.candidates.push_back(std::move(record));
      }
      report_.poses += static_cast<int64_t>(count);
    }
    for (const auto& [key, value] : pose_dict.dict_items()) {
      if (key->IsStringLike() && !text_of.count(NormaliseAffordanceText(Text(*key)))) {
        notes_ignored_poses_.insert(Text(*key));
      }
    }
    return p;
  }

  std::map<std::string, std::string> ReadSplitsFile() const {
    std::map<std::string, std::string> splits;
    const std::string text = ReadFileOrThrow(options_.splits_file);
    std::istringstream in(text);
    std::string line;
    int line_no = 0;
    while (std::getline(in, line)) {
      ++line_no;
      if (!line.empty() && line.back() == '\r') line.pop_back();
      std::istringstream words(line);
      std::string id, split, extra;
      if (!(words >> id) || id[0] == '#') continue;
      const std::string where = "line " + std::to_string(line_no);
      if (!(words >> split) || (words >> extra)) {
        throw InputError(options_.splits_file, where, "expected '<shape_id> <train|val|test>'");
      }
      if (split != "train" && split != "val" && split != "test") {
        throw InputError(options_.splits_file, where,
                         "split '" + split + "'; expected train, val or test");
      }
      if (!splits.emplace(id, split).second) {
        throw InputError(options_.splits_file, where, "shape_id '" + id + "' listed twice");
      }
    }
    return splits;
  }

  Import3dapReport Run(const std::string& out_dir) {
    report_.out_dir = out_dir;
    CheckOutputFree(out_dir);

    const pickle::Document doc = pickle::ParseFile(pkl_);
    const Value& root = doc.root();
    if (!root.IsSequence()) {
      Fail("", "expected a list of shape dicts (the 3DAP full_shape_release.pkl layout), got " +
                   root.Describe());
    }
    if (root.items().empty()) Fail("", "the list of shapes is empty");

    std::vector<Parsed> objects;
    objects.reserve(root.items().size());
    std::set<std::string> used_ids;
    for (size_t i = 0; i < root.items().size(); ++i) {
      Parsed p = ParseEntry(*root.items()[i], i);
      if (i > 0 && p.cloud.size() != objects[0].cloud.size()) {
        Fail("[" + std::to_string(i) + "] shape_id '" + Printable(p.original_id) +
                 "'.full_shape.coordinate",
             std::to_string(p.cloud.size()) + " points, but object 0 has " +
                 std::to_string(objects[0].cloud.size()) + " (a dataset has one cloud size)");
      }
      const std::string id = UniqueId(p.original_id, used_ids);
      if (id != p.original_id) report_.renamed_ids[p.original_id] = id;
      std::string category = NormaliseAffordanceText(p.original_category);
      if (category != p.original_category) {
        report_.renamed_categories[p.original_category] = category;
      }
      p.grasps.object_id = id;
      p.grasps.category = category;
      objects.push_back(std::move(p));
    }

    // Splits: 7:1:2 by object after a seeded shuffle, or as the splits file says.
    std::vector<std::string> split_of(objects.size());
    std::string split_method;
    if (!options_.splits_file.empty()) {
      const std::map<std::string, std::string> splits = ReadSplitsFile();
      for (size_t i = 0; i < objects.size(); ++i) {
        auto it = splits.find(objects[i].original_id);
        if (it == splits.end()) {
          throw InputError(
              options_.splits_file, "",
              "shape_id '" + objects[i].original_id + "' of " + pkl_ + " has no split");
        }
        split_of[i] = it->second;
      }
      split_method = "from " + options_.splits_file;
    } else {
      std::vector<size_t> order(objects.size());
      for (size_t i = 0; i < order.size(); ++i) order[i] = i;
      Rng rng(DeriveSeed(options_.seed, {HashString("3dap-import-split")}));
      for (size_t i = order.size(); i > 1; --i) {  // Fisher-Yates
        std::swap(order[i - 1], order[rng.UniformInt(i)]);
      }
      const size_t n = order.size();
      const size_t n_train = n * 7 / 10, n_val = n / 10;
      for (size_t rank = 0; rank < n; ++rank) {
        split_of[order[rank]] = rank < n_train ? "train" : rank < n_train + n_val ? "val" : "test";
      }
      split_method =
          "seeded shuffle (xoshiro256** via DeriveSeed(seed, '3dap-import-split'), Fisher-Yates), "
          "then first 70 % train, next 10 % val, rest test. Not Python's random.shuffle: the "
          "official split depends on MT19937 state after set_random_seed(1) and on whatever "
          "consumed Python's random before the shuffle, so it cannot be reproduced here; pass "
          "--splits FILE with the official shape_ids to match it.";
    }

    DatasetManifest manifest;
    manifest.seed = options_.seed;
    manifest.source = "3dap-import";
    manifest.gripper = options_.keep_franka_poses ? kGripperFrankaHand : kGripperRobotiq2f85;
    report_.gripper = manifest.gripper;
    manifest.points_per_cloud = static_cast<int>(objects[0].cloud.size());
    std::set<std::string> vocabulary, categories;
    for (size_t i = 0; i < objects.size(); ++i) {
      DatasetObjectEntry e;
      e.id = objects[i].grasps.object_id;
      e.category = objects[i].grasps.category;
      e.split = split_of[i];
      SetObjectFiles(e);
      e.origin.kind = "3dap-import";
      manifest.objects.push_back(e);
      categories.insert(e.category);
      for (const AffordanceLabels& a : objects[i].cloud.affordances) vocabulary.insert(a.text);
      ++report_.split_objects[e.split];
    }
    manifest.affordances.assign(vocabulary.begin(), vocabulary.end());

    report_.objects = static_cast<int>(objects.size());
    report_.categories = static_cast<int>(categories.size());
    report_.affordances = static_cast<int>(vocabulary.size());
    report_.points_per_cloud = manifest.points_per_cloud;
    if (missing_pose_lists_ > 0) {
      report_.notes.push_back(std::to_string(missing_pose_lists_) +
                              " (object, affordance) pairs have a label but no 'pose' entry; "
                              "imported with no poses");
    }
    for (const std::string& key : notes_ignored_labels_) {
      report_.notes.push_back("label '" + key +
                              "' of an object that does not list it in 'affordance' was ignored");
    }
    for (const std::string& key : notes_ignored_poses_) {
      report_.notes.push_back("poses for '" + key +
                              "' of an object that does not list it in 'affordance' were ignored");
    }
    if (report_.binarised_labels > 0) {
      report_.notes.push_back(std::to_string(report_.binarised_labels) +
                              " fractional label values binarised at " +
                              std::to_string(options_.binarize_threshold));
    }

    WriteAll(out_dir, manifest, objects, split_method);
    return report_;
  }

 private:
  static std::string SafeId(const std::string& original) {
    std::string id;
    for (char c : original) {
      const unsigned char u = static_cast<unsigned char>(c);
      id += (std::isalnum(u) || c == '-' || c == '_' || c == '.') ? c : '_';
    }
    if (id.empty() || id[0] == '.') id = "obj" + id;
    if (id.size() > 100) id.resize(100);
    return id;
  }
  static std::string UniqueId(const std::string& original, std::set<std::string>& used) {
    const std::string base = SafeId(original);
    std::string id = base;
    for (int k = 2; !used.insert(id).second; ++k) id = base + "-" + std::to_string(k);
    return id;
  }

  void CheckOutputFree(const std::string& out_dir) const {
    std::error_code ec;
    if (!fs::exists(out_dir, ec)) return;
    if (!fs::is_directory(out_dir, ec) || !fs::is_empty(out_dir, ec)) {
      throw InputError(out_dir, "--out",
                       "already exists and is not an empty folder; choose a new folder");
    }
  }

  void WriteAll(const std::string& out_dir, DatasetManifest& manifest,
                const std::vector<Parsed>& objects, const std::string& split_method) {
    fs::path out = fs::absolute(fs::path(out_dir)).lexically_normal();
    if (out.filename().empty()) out = out.parent_path();  // "DIR/" -> "DIR"
    const fs::path parent = out.parent_path();
    CreateDirectories(parent.string(), "--out");
    const fs::path tmp =
        parent / ("." + out.filename().string() + ".import-" + std::to_string(getpid()));
    std::error_code ec;
    fs::remove_all(tmp, ec);
    CreateDirectories((tmp / "objects").string(), "--out");
    // Removes the half-written folder on any failure.
    struct Cleanup {
      fs::path path;
      bool armed = true;
      ~Cleanup() {
        if (armed) {
          std::error_code ignored;
          fs::remove_all(path, ignored);
        }
      }
    } cleanup{tmp};

    {
      ProgressBar bar("import-3dap", objects.size(), "objects", options_.progress);
      for (size_t i = 0; i < objects.size(); ++i) {
        const DatasetObjectEntry& e = manifest.objects[i];
        WriteCloudPly((tmp / e.cloud_file).string(), objects[i].cloud);
        WriteObjectGrasps((tmp / e.grasps_file).string(), objects[i].grasps);
        bar.Advance();
      }
      bar.Finish();
    }

    nlohmann::json j;
    j["format"] = "affordbench-3dap-import-report";
    j["version"] = 2;  // 2: poses converted to the 2F-85 by default, "gripper" added
    j["source_file"] = fs::path(pkl_).filename().string();
    j["seed"] = options_.seed;
    j["split_method"] = split_method;
    j["objects"] = report_.objects;
    j["categories"] = report_.categories;
    j["affordances"] = report_.affordances;
    j["poses"] = report_.poses;
    j["points_per_cloud"] = report_.points_per_cloud;
    j["splits"] = report_.split_objects;
    j["renamed_affordances"] = report_.renamed_affordances;
    j["renamed_categories"] = report_.renamed_categories;
    j["renamed_ids"] = report_.renamed_ids;
    j["pose_conversion"] =
        "4x4 X_OG -> [qx,qy,qz,qw,tx,ty,tz], quaternion scalar-last with qw >= 0; rotations "
        "checked (max |R^T R - I| and |det R - 1| <= " +
        std::to_string(options_.rotation_tolerance) + ") and re-orthonormalised; " +
        (options_.keep_franka_poses
             ? std::string("kept for the Franka hand (gripper franka-hand: not trainable or "
                           "executable as 2F-85 poses)")
             : std::string("converted from the Franka hand (TCP 0.1034 m along +z of G) to the "
                           "2F-85 base (open pad centre 0.1303 m along +z): same orientation, "
                           "base 0.0269 m further back along the approach"));
    j["gripper"] = report_.gripper;
    j["grasp_region"] =
        "3DAP has one region per affordance; grasp_region = region, so for function words "
        "(cut, pour, contain, ...) affordance-consistent success means both pads on the word's "
        "own region, not on a part held to use it";
    j["binarised_labels"] = report_.binarised_labels;
    j["notes"] = report_.notes;
    nlohmann::json originals = nlohmann::json::object();
    for (size_t i = 0; i < objects.size(); ++i) {
      originals[manifest.objects[i].id] = {{"shape_id", objects[i].original_id},
                                           {"semantic class", objects[i].original_category}};
    }
    j["original_names"] = std::move(originals);
    WriteFileAtomic((tmp / "import_report.json").string(), j.dump(2) + "\n");

    manifest.dir = tmp.string();
    WriteDatasetManifest(manifest);
    manifest.dir = out.string();

    CheckOutputFree(out.string());
    if (std::rename(tmp.c_str(), out.c_str()) != 0) {
      throw InputError(
          out.string(), "--out",
          std::string("cannot move the finished dataset into place: ") + std::strerror(errno));
    }
    cleanup.armed = false;
  }

  std::string pkl_;
  Import3dapOptions options_;
  Import3dapReport report_;
  int missing_pose_lists_ = 0;
  std::set<std::string> notes_ignored_labels_;
  std::set<std::string> notes_ignored_poses_;
};

}  // namespace

std::string NormaliseAffordanceText(const std::string& original) {
  std::string out;
  bool space = false;
  for (char c : original) {
    const unsigned char u = static_cast<unsigned char>(c);
    if (c == '_' || std::isspace(u)) {
      space = !out.empty();
      continue;
    }
    if (space) out += ' ';
    space = false;
    out += static_cast<char>(std::tolower(u));
  }
  return out;
}

Import3dapReport ImportThreeDap(const std::string& pkl_path, const std::string& out_dir,
                                const Import3dapOptions& options) {
  return Importer(pkl_path, options).Run(out_dir);
}

}  // namespace affordbench
