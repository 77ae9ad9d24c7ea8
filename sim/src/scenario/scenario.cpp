#include "affordbench/sim/scenario.h"

#include <sys/stat.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <set>

#include "affordbench/core/error.h"
#include "affordbench/core/files.h"
#include "affordbench/sim/object.h"

namespace affordbench {
namespace {

bool FileExists(const std::string& path) {
  struct stat st {};
  return stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

std::string Stem(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  std::string name = slash == std::string::npos ? path : path.substr(slash + 1);
  const size_t dot = name.find_last_of('.');
  return dot == std::string::npos || dot == 0 ? name : name.substr(0, dot);
}

// Reads one YAML mapping strictly: every key must be consumed, or Finish() names the unknown
// one. Errors carry "file:line" and the key path.
// An InputError at `at`'s line of `source` (the file alone when the node has no position).
[[noreturn]] void FailAt(const std::string& source, const YAML::Node& at,
                         const std::string& key_path, const std::string& problem) {
  const YAML::Mark mark = at.Mark();
  const std::string where = mark.line >= 0 ? source + ":" + std::to_string(mark.line + 1) : source;
  throw InputError(where, key_path, problem);
}

class StrictMap {
 public:
  StrictMap(const YAML::Node& node, std::string path, const std::string& source)
      : node_(node), path_(std::move(path)), source_(source) {
    if (!node_.IsMap()) Fail(node_, path_, "expected a mapping (key: value pairs)");
  }

  bool Has(const std::string& key) const { return static_cast<bool>(node_[key]); }

  YAML::Node Take(const std::string& key) {
    taken_.insert(key);
    return node_[key];
  }

  std::string KeyPath(const std::string& key) const {
    return path_.empty() ? key : path_ + "." + key;
  }

  std::string String(const std::string& key, const std::string& fallback, bool required = false) {
    const YAML::Node v = Take(key);
    if (!v) {
      if (required) Fail(node_, KeyPath(key), "is required (a string)");
      return fallback;
    }
    if (!v.IsScalar()) Fail(v, KeyPath(key), "expected a string");
    return v.Scalar();
  }

  double Number(const std::string& key, double fallback, double lo, double hi) {
    const YAML::Node v = Take(key);
    if (!v) return fallback;
    double x = 0;
    if (!v.IsScalar() || !YAML::convert<double>::decode(v, x) || !std::isfinite(x)) {
      Fail(v, KeyPath(key), "expected a number, got " + Describe(v));
    }
    if (x < lo || x > hi) {
      Fail(v, KeyPath(key),
           "expected a number in [" + Format(lo) + ", " + Format(hi) + "], got " + v.Scalar());
    }
    return x;
  }

  int64_t Integer(const std::string& key, int64_t fallback, int64_t lo, int64_t hi) {
    const YAML::Node v = Take(key);
    if (!v) return fallback;
    int64_t x = 0;
    if (!v.IsScalar() || !YAML::convert<int64_t>::decode(v, x)) {
      Fail(v, KeyPath(key), "expected an integer, got " + Describe(v));
    }
    if (x < lo || x > hi) {
      Fail(v, KeyPath(key),
           "expected an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " +
               v.Scalar());
    }
    return x;
  }

  bool Bool(const std::string& key, bool fallback) {
    const YAML::Node v = Take(key);
    if (!v) return fallback;
    bool x = false;
    if (!v.IsScalar() || !YAML::convert<bool>::decode(v, x)) {
      Fail(v, KeyPath(key), "expected true or false, got " + Describe(v));
    }
    return x;
  }

  void Finish() const {
    for (const auto& item : node_) {
      const std::string key = item.first.Scalar();
      if (!taken_.count(key)) {
        std::string known;
        for (const auto& k : taken_) known += (known.empty() ? "" : ", ") + k;
        Fail(item.first, KeyPath(key), "unknown key; expected one of: " + known);
      }
    }
  }

  [[noreturn]] void Fail(const YAML::Node& at, const std::string& key_path,
                         const std::string& problem) const {
    FailAt(source_, at, key_path, problem);
  }

  static std::string Describe(const YAML::Node& v) {
    if (v.IsScalar()) return "'" + v.Scalar() + "'";
    if (v.IsSequence()) return "a list";
    if (v.IsMap()) return "a mapping";
    return "nothing";
  }

 private:
  static std::string Format(double x) {
    if (x == std::numeric_limits<double>::max()) return "inf";
    char buffer[32];
    std::snprintf(buffer, sizeof(buffer), "%g", x);
    return buffer;
  }

  YAML::Node node_;
  std::string path_;
  const std::string& source_;
  std::set<std::string> taken_;
};

constexpr double kInf = std::numeric_limits<double>::max();

class Parser {
 public:
  Parser(std::string source, std::string base_dir)
      : source_(std::move(source)), base_dir_(std::move(base_dir)) {}

  Scenario Parse(const YAML::Node& root) {
    Scenario s;
    s.source = source_;
    StrictMap top(root, "", source_);
    s.name = top.String("name", Stem(source_));
    if (s.name.empty() || s.name.find('/') != std::string::npos) {
      top.Fail(top.Take("name"), "name", "expected a non-empty name without '/'");
    }
    s.seed = static_cast<uint64_t>(top.Integer("seed", 0, 0, std::numeric_limits<int64_t>::max()));
    s.threads = static_cast<int>(top.Integer("threads", 0, 0, 256));
    s.poses_per_query = static_cast<int>(top.Integer("poses_per_query", 8, 1, 100000));
    s.ground_truth_candidates =
        static_cast<int>(top.Integer("ground_truth_candidates", 0, 0, 100000));
    s.report = top.Bool("report", true);
    s.strict = top.Bool("strict", false);
    s.out_dir = top.String("out", "runs/" + s.name);

    if (top.Has("model")) {
      s.model = ResolveExisting(top, "model", top.String("model", ""));
    } else {
      s.model = DataPath("assets/models/3dapnet-default.abck");
    }

    if (top.Has("sampler")) {
      StrictMap m(top.Take("sampler"), "sampler", source_);
      s.sampler.name = m.String("name", s.sampler.name);
      if (s.sampler.name != "ddim" && s.sampler.name != "ddpm" && s.sampler.name != "fast") {
        m.Fail(m.Take("name"), "sampler.name",
               "expected 'ddim', 'ddpm' or 'fast', got '" + s.sampler.name + "'");
      }
      const int default_steps = s.sampler.name == "fast" ? kFastSamplerDefaultSteps : 50;
      s.sampler.steps = static_cast<int>(m.Integer("steps", default_steps, 1, 1000));
      s.sampler.guidance = m.Number("guidance", s.sampler.guidance, 0.0, 100.0);
      if (m.Has("select")) s.sampler.select = ParseSelections(m);
      s.sampler.oversample =
          static_cast<int>(m.Integer("oversample", s.sampler.oversample, 1, 1000));
      s.sampler.refine_steps =
          static_cast<int>(m.Integer("refine_steps", s.sampler.refine_steps, 0, 1000));
      s.sampler.pool_steps =
          static_cast<int>(m.Integer("pool_steps", DefaultPoolSteps(s.sampler.steps), 1, 1000));
      s.sampler.pool_guidance = m.Number("pool_guidance", s.sampler.pool_guidance, 0.0, 100.0);
      m.Finish();
    }

    if (top.Has("protocol")) {
      s.protocol = ParseProtocol(top.Take("protocol"), source_);
    }

    if (top.Has("view")) s.views = ParseViews(top.Take("view"), "view");
    ParseObjects(top, &s);
    ParseQueries(top, &s);
    top.Finish();
    return s;
  }

 private:
  // sampler.select: one selection name or a non-empty list of distinct ones.
  static std::vector<std::string> ParseSelections(StrictMap& m) {
    const YAML::Node v = m.Take("select");
    const char* expected = "expected raw, evaluator or a list of them (e.g. [raw, evaluator])";
    std::vector<YAML::Node> items;
    if (v.IsScalar()) {
      items.push_back(v);
    } else if (v.IsSequence() && v.size() > 0) {
      for (const auto& item : v) items.push_back(item);
    } else {
      m.Fail(v, "sampler.select", std::string(expected) + ", got " + StrictMap::Describe(v));
    }
    std::vector<std::string> out;
    for (size_t i = 0; i < items.size(); ++i) {
      const std::string path =
          v.IsSequence() ? "sampler.select[" + std::to_string(i) + "]" : "sampler.select";
      if (!items[i].IsScalar() ||
          (items[i].Scalar() != "raw" && items[i].Scalar() != "evaluator")) {
        m.Fail(items[i], path, std::string(expected) + ", got " + StrictMap::Describe(items[i]));
      }
      for (const std::string& seen : out) {
        if (seen == items[i].Scalar()) {
          m.Fail(items[i], path, "selection '" + seen + "' is listed twice");
        }
      }
      out.push_back(items[i].Scalar());
    }
    return out;
  }

  void ParseObjects(StrictMap& top, Scenario* s) {
    const YAML::Node list = top.Take("objects");
    if (!list)
      top.Fail(YAML::Node(), "objects", "is required: a list of generated or mesh objects");
    if (!list.IsSequence() || list.size() == 0) {
      top.Fail(list, "objects", "expected a non-empty list");
    }
    std::set<std::string> mesh_ids;
    for (size_t i = 0; i < list.size(); ++i) {
      const std::string path = "objects[" + std::to_string(i) + "]";
      StrictMap item(list[i], path, source_);
      ObjectSpec spec;
      spec.where = source_ + ":" + std::to_string(list[i].Mark().line + 1) + " " + path;
      const bool generated = item.Has("generated");
      const bool mesh = item.Has("mesh");
      if (generated == mesh) {
        item.Fail(list[i], path, "expected exactly one of 'generated' or 'mesh'");
      }
      if (generated) {
        spec.kind = ObjectSpec::Kind::kGenerated;
        StrictMap g(item.Take("generated"), path + ".generated", source_);
        spec.generated.category = g.String("category", "", true);
        spec.generated.count = static_cast<int>(g.Integer("count", 1, 1, 100000));
        spec.generated.seed =
            static_cast<uint64_t>(g.Integer("seed", 0, 0, std::numeric_limits<int64_t>::max()));
        // Taken whether given or not, so that an unknown key's message lists it.
        if (const YAML::Node shapes = g.Take("shapes")) {
          if (!shapes.IsScalar() || (shapes.Scalar() != "v1" && shapes.Scalar() != "v2")) {
            g.Fail(shapes, path + ".generated.shapes",
                   "expected v1 or v2, got " + StrictMap::Describe(shapes));
          }
          spec.generated.shapes = shapes.Scalar();
        }
        g.Finish();
      } else {
        spec.kind = ObjectSpec::Kind::kMesh;
        StrictMap m(item.Take("mesh"), path + ".mesh", source_);
        spec.mesh.file = ResolveExisting(m, "file", m.String("file", "", true));
        spec.mesh.id = m.String("id", Stem(spec.mesh.file));
        if (m.Has("scale")) {
          const YAML::Node scale = m.Take("scale");
          if (!scale.IsScalar()) {
            m.Fail(
                scale, path + ".mesh.scale",
                "expected m, cm, mm, in or a positive number, got " + StrictMap::Describe(scale));
          }
          try {
            spec.mesh.scale = ParseScale(scale.Scalar(), "");
          } catch (const InputError&) {
            m.Fail(scale, path + ".mesh.scale",
                   "expected m, cm, mm, in or a positive number, got '" + scale.Scalar() + "'");
          }
        }
        spec.mesh.up = m.String("up", "z");
        try {
          UpAxisRotation(spec.mesh.up, "");
        } catch (const InputError&) {
          m.Fail(m.Take("up"), path + ".mesh.up",
                 "expected one of z, y, x, -z, -y, -x, got '" + spec.mesh.up + "'");
        }
        spec.mesh.mass_kg = m.Number("mass_kg", 0.0, 1e-6, 1e4);
        spec.mesh.density_kg_m3 = m.Number("density", 0.0, 1e-3, 1e5);
        if (m.Has("labels"))
          spec.mesh.labels = ResolveExisting(m, "labels", m.String("labels", ""));
        spec.mesh.category = m.String("category", "mesh");
        if (!mesh_ids.insert(spec.mesh.id).second) {
          m.Fail(list[i], path + ".mesh.id", "duplicate object id '" + spec.mesh.id + "'");
        }
        m.Finish();
      }
      if (item.Has("view")) spec.views = ParseViews(item.Take("view"), path + ".view");
      item.Finish();
      s->objects.push_back(std::move(spec));
    }
  }

  // `view`: full, one camera mapping, or a non-empty list of them (names unique).
  std::vector<ViewSpec> ParseViews(const YAML::Node& node, const std::string& path) {
    std::vector<ViewSpec> views;
    if (node.IsSequence()) {
      if (node.size() == 0) {
        Fail(node, path, "expected full, a camera mapping or a non-empty list of them");
      }
      for (size_t i = 0; i < node.size(); ++i) {
        views.push_back(ParseView(node[i], path + "[" + std::to_string(i) + "]", i));
      }
    } else {
      views.push_back(ParseView(node, path, 0));
    }
    std::set<std::string> names;
    for (size_t i = 0; i < views.size(); ++i) {
      if (!names.insert(views[i].name).second) {
        Fail(
            node.IsSequence() ? node[i] : node, path,
            "view '" + views[i].name + "' repeats; give each view of a sweep its own pose or name");
      }
    }
    return views;
  }

  ViewSpec ParseView(const YAML::Node& node, const std::string& path, size_t index) {
    ViewSpec v;
    if (node.IsScalar()) {
      if (node.Scalar() != "full") {
        Fail(node, path,
             "expected full or {camera: d435, azimuth_deg, elevation_deg, distance_m, noise}, "
             "got '" +
                 node.Scalar() + "'");
      }
      return v;
    }
    if (!node.IsMap()) {
      Fail(node, path, "expected full or a camera mapping, got " + StrictMap::Describe(node));
    }
    StrictMap m(node, path, source_);
    v.full = false;
    v.camera = m.String("camera", "d435");
    if (v.camera != "d435")
      m.Fail(m.Take("camera"), path + ".camera", "expected d435, got '" + v.camera + "'");
    v.azimuth_deg = m.Number("azimuth_deg", 0.0, -3600.0, 3600.0);
    v.elevation_deg = m.Number("elevation_deg", 30.0, -90.0, 90.0);
    v.distance_m = m.Number("distance_m", 0.5, 0.01, 100.0);
    v.noise = m.Bool("noise", false);
    if (m.Has("X_OC")) {
      const YAML::Node x = m.Take("X_OC");
      if (!x.IsSequence() || x.size() != 7) {
        m.Fail(x, path + ".X_OC",
               "expected [qx, qy, qz, qw, tx, ty, tz] (7 numbers, scalar last, metres)");
      }
      for (int k = 0; k < 7; ++k) {
        double value = 0;
        if (!x[k].IsScalar() || !YAML::convert<double>::decode(x[k], value) ||
            !std::isfinite(value)) {
          m.Fail(x[k], path + ".X_OC", "expected 7 finite numbers [qx, qy, qz, qw, tx, ty, tz]");
        }
        v.X_OC[k] = value;
      }
      const double q = std::sqrt(v.X_OC[0] * v.X_OC[0] + v.X_OC[1] * v.X_OC[1] +
                                 v.X_OC[2] * v.X_OC[2] + v.X_OC[3] * v.X_OC[3]);
      if (!(q > 1e-9)) m.Fail(x, path + ".X_OC", "the quaternion must not be zero");
      v.has_X_OC = true;
      if (m.Has("azimuth_deg") || m.Has("elevation_deg") || m.Has("distance_m")) {
        m.Fail(x, path + ".X_OC",
               "give either X_OC or azimuth_deg/elevation_deg/distance_m, not both");
      }
    }
    char name[96];
    if (v.has_X_OC) {
      std::snprintf(name, sizeof(name), "%s_xoc%zu%s", v.camera.c_str(), index,
                    v.noise ? "_noise" : "");
    } else {
      std::snprintf(name, sizeof(name), "%s_az%g_el%g_d%g%s", v.camera.c_str(), v.azimuth_deg,
                    v.elevation_deg, v.distance_m, v.noise ? "_noise" : "");
    }
    v.name = m.String("name", name);
    if (v.name.empty() || v.name == "full" || v.name.find_first_of("/@ ") != std::string::npos) {
      m.Fail(m.Take("name"), path + ".name",
             "expected a non-empty name other than full, without '/', '@' or spaces");
    }
    m.Finish();
    return v;
  }

  [[noreturn]] void Fail(const YAML::Node& at, const std::string& key_path,
                         const std::string& problem) const {
    FailAt(source_, at, key_path, problem);
  }

  void ParseQueries(StrictMap& top, Scenario* s) {
    const YAML::Node list = top.Take("queries");
    if (!list) top.Fail(YAML::Node(), "queries", "is required: a list of affordance texts");
    if (!list.IsSequence() || list.size() == 0) {
      top.Fail(list, "queries", "expected a non-empty list of texts or {text, ground_truth}");
    }
    std::set<std::string> seen;
    for (size_t i = 0; i < list.size(); ++i) {
      const std::string path = "queries[" + std::to_string(i) + "]";
      QuerySpec q;
      if (list[i].IsScalar()) {
        q.text = list[i].Scalar();
      } else {
        StrictMap m(list[i], path, source_);
        q.text = m.String("text", "", true);
        q.ground_truth = m.String("ground_truth", "");
        m.Finish();
      }
      if (!IsUsableText(q.text)) {
        top.Fail(
            list[i], path,
            "expected a non-empty affordance text of printable characters (at most 200 bytes)");
      }
      if (q.ground_truth.empty()) q.ground_truth = q.text;
      if (!seen.insert(q.text).second) top.Fail(list[i], path, "duplicate query '" + q.text + "'");
      s->queries.push_back(std::move(q));
    }
  }

  static bool IsUsableText(const std::string& text) {
    if (text.empty() || text.size() > 200) return false;
    bool any_visible = false;
    for (unsigned char c : text) {
      if (c < 0x20 || c == 0x7f) return false;
      if (c != ' ') any_visible = true;
    }
    return any_visible;
  }

  std::string ResolveExisting(StrictMap& map, const std::string& key, const std::string& value) {
    if (value.empty()) map.Fail(map.Take(key), map.KeyPath(key), "expected a file path");
    std::vector<std::string> candidates;
    if (value[0] == '/') {
      candidates.push_back(value);
    } else {
      candidates.push_back(base_dir_.empty() ? value : base_dir_ + "/" + value);
      candidates.push_back(DataPath(value));
    }
    for (const auto& c : candidates) {
      if (FileExists(c)) return c;
    }
    map.Fail(map.Take(key), map.KeyPath(key),
             "file '" + value + "' not found (looked in " + candidates.front() +
                 (candidates.size() > 1 ? " and " + candidates.back() : "") + ")");
  }

  std::string source_;
  std::string base_dir_;
};

}  // namespace

Scenario ParseScenario(const std::string& yaml_text, const std::string& source,
                       const std::string& base_dir) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw InputError(source + ":" + std::to_string(e.mark.line + 1), "",
                     "malformed YAML: " + e.msg);
  }
  if (!root || root.IsNull()) throw InputError(source, "", "empty scenario; expected a mapping");
  return Parser(source, base_dir).Parse(root);
}

Scenario LoadScenario(const std::string& path) {
  const std::string text = ReadFileOrThrow(path);
  const size_t slash = path.find_last_of('/');
  const std::string base_dir = slash == std::string::npos ? "." : path.substr(0, slash);
  return ParseScenario(text, path, base_dir);
}

}  // namespace affordbench
