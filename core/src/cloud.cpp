// PLY writer and reader for labelled clouds. Layout (core/README.md): one `vertex` element
// with float x y z [nx ny nz] and, per affordance, two uchar properties (region and grasp
// region) whose names are sanitised texts; the exact texts and kinds are header comments
//   comment affordance <region property> <grasp property> <grasp_type 0|1> <text>
// so that Open3D/CloudCompare see plain scalar fields and AffordBench gets the texts back.
#include "affordbench/core/cloud.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <map>
#include <set>
#include <sstream>

#include "affordbench/core/error.h"
#include "affordbench/core/files.h"

namespace affordbench {

int LabelledCloud::FindAffordance(const std::string& text) const {
  for (size_t i = 0; i < affordances.size(); ++i) {
    if (affordances[i].text == text) return static_cast<int>(i);
  }
  return -1;
}

namespace {

std::string SanitisePropertyName(const std::string& text) {
  std::string name;
  for (char c : text) {
    const unsigned char u = static_cast<unsigned char>(c);
    if (std::isalnum(u)) {
      name += static_cast<char>(std::tolower(u));
    } else if (!name.empty() && name.back() != '_') {
      name += '_';
    }
  }
  while (!name.empty() && name.back() == '_') name.pop_back();
  return name.empty() ? "affordance" : name;
}

void AppendBytes(std::string& out, const void* data, size_t n) {
  out.append(static_cast<const char*>(data), n);
}

void CheckCloudConsistent(const std::string& path, const LabelledCloud& cloud) {
  const size_t n = cloud.points.size();
  if (!cloud.normals.empty() && cloud.normals.size() != n) {
    throw InputError(path, "normals",
                     "has " + std::to_string(cloud.normals.size()) + " normals for " +
                         std::to_string(n) + " points");
  }
  for (const auto& a : cloud.affordances) {
    if (a.region.size() != n || a.grasp_region.size() != n) {
      throw InputError(path, "affordance '" + a.text + "'",
                       "label arrays must have one entry per point (" + std::to_string(n) + ")");
    }
    if (a.text.find('\n') != std::string::npos || a.text.empty()) {
      throw InputError(path, "affordance", "text must be non-empty and on one line");
    }
  }
}

}  // namespace

void WriteCloudPly(const std::string& path, const LabelledCloud& cloud) {
  CheckCloudConsistent(path, cloud);
  const bool has_normals = !cloud.normals.empty();
  std::set<std::string> used = {"x", "y", "z", "nx", "ny", "nz"};
  std::vector<std::pair<std::string, std::string>> names;  // (region, grasp region)
  for (size_t i = 0; i < cloud.affordances.size(); ++i) {
    const std::string base = SanitisePropertyName(cloud.affordances[i].text);
    std::string region = base;
    std::string grasp = "grasp_region_" + base;
    if (used.count(region) || used.count(grasp)) {
      region = base + "_" + std::to_string(i);
      grasp = "grasp_region_" + region;
    }
    used.insert(region);
    used.insert(grasp);
    names.emplace_back(region, grasp);
  }

  std::ostringstream header;
  header << "ply\nformat binary_little_endian 1.0\n";
  header << "comment affordbench labelled cloud 1 (O frame, metres)\n";
  for (size_t i = 0; i < cloud.affordances.size(); ++i) {
    header << "comment affordance " << names[i].first << ' ' << names[i].second << ' '
           << (cloud.affordances[i].grasp_type ? 1 : 0) << ' ' << cloud.affordances[i].text << '\n';
  }
  header << "element vertex " << cloud.points.size() << '\n';
  header << "property float x\nproperty float y\nproperty float z\n";
  if (has_normals) header << "property float nx\nproperty float ny\nproperty float nz\n";
  for (const auto& [region, grasp] : names) {
    header << "property uchar " << region << "\nproperty uchar " << grasp << '\n';
  }
  header << "end_header\n";

  std::string out = header.str();
  const size_t stride = 12 + (has_normals ? 12 : 0) + 2 * cloud.affordances.size();
  out.reserve(out.size() + stride * cloud.points.size());
  static_assert(sizeof(float) == 4, "PLY floats are 4 bytes");
  for (size_t p = 0; p < cloud.points.size(); ++p) {
    // The project only targets little-endian hosts (x86-64, aarch64).
    AppendBytes(out, cloud.points[p].data(), 12);
    if (has_normals) AppendBytes(out, cloud.normals[p].data(), 12);
    for (const auto& a : cloud.affordances) {
      out += static_cast<char>(a.region[p] ? 1 : 0);
      out += static_cast<char>(a.grasp_region[p] ? 1 : 0);
    }
  }
  WriteFileAtomic(path, out);
}

namespace {

enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

bool ParsePlyType(const std::string& name, PlyType* type) {
  static const std::map<std::string, PlyType> kTypes = {
      {"char", PlyType::kInt8},      {"int8", PlyType::kInt8},       {"uchar", PlyType::kUint8},
      {"uint8", PlyType::kUint8},    {"short", PlyType::kInt16},     {"int16", PlyType::kInt16},
      {"ushort", PlyType::kUint16},  {"uint16", PlyType::kUint16},   {"int", PlyType::kInt32},
      {"int32", PlyType::kInt32},    {"uint", PlyType::kUint32},     {"uint32", PlyType::kUint32},
      {"float", PlyType::kFloat32},  {"float32", PlyType::kFloat32}, {"double", PlyType::kFloat64},
      {"float64", PlyType::kFloat64}};
  const auto it = kTypes.find(name);
  if (it == kTypes.end()) return false;
  *type = it->second;
  return true;
}

size_t PlyTypeSize(PlyType type) {
  switch (type) {
    case PlyType::kInt8:
    case PlyType::kUint8:
      return 1;
    case PlyType::kInt16:
    case PlyType::kUint16:
      return 2;
    case PlyType::kInt32:
    case PlyType::kUint32:
    case PlyType::kFloat32:
      return 4;
    case PlyType::kFloat64:
      return 8;
  }
  return 0;
}

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kFloat32;
  bool is_list = false;
  PlyType count_type = PlyType::kUint8;
};

struct PlyElement {
  std::string name;
  size_t count = 0;
  std::vector<PlyProperty> properties;
};

double DecodeBinary(const unsigned char* p, PlyType type, bool big_endian) {
  unsigned char b[8];
  const size_t n = PlyTypeSize(type);
  for (size_t i = 0; i < n; ++i) b[i] = big_endian ? p[n - 1 - i] : p[i];
  switch (type) {
    case PlyType::kInt8: {
      int8_t v;
      std::memcpy(&v, b, 1);
      return v;
    }
    case PlyType::kUint8:
      return b[0];
    case PlyType::kInt16: {
      int16_t v;
      std::memcpy(&v, b, 2);
      return v;
    }
    case PlyType::kUint16: {
      uint16_t v;
      std::memcpy(&v, b, 2);
      return v;
    }
    case PlyType::kInt32: {
      int32_t v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case PlyType::kUint32: {
      uint32_t v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case PlyType::kFloat32: {
      float v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case PlyType::kFloat64: {
      double v;
      std::memcpy(&v, b, 8);
      return v;
    }
  }
  return 0.0;
}

struct AffordanceColumns {
  std::string text;
  bool grasp_type = true;
  int region_column = -1;
  int grasp_column = -1;
};

// The file's bytes read line by line (the header, ASCII bodies); errors name the current line.
class PlyText {
 public:
  PlyText(std::string path, std::string data) : path_(std::move(path)), data_(std::move(data)) {}
  bool NextLine(std::string* line) {
    if (pos_ >= data_.size()) return false;
    size_t end = data_.find('\n', pos_);
    if (end == std::string::npos) end = data_.size();
    *line = data_.substr(pos_, end - pos_);
    if (!line->empty() && line->back() == '\r') line->pop_back();
    pos_ = end + 1;
    ++line_number_;
    return true;
  }
  InputError Fail(const std::string& problem) const {
    return InputError(path_, "line " + std::to_string(line_number_), problem);
  }
  const std::string& path() const { return path_; }
  const std::string& data() const { return data_; }
  size_t pos() const { return pos_; }  // the first byte after the last line read

 private:
  std::string path_;
  std::string data_;
  size_t pos_ = 0;
  int line_number_ = 0;
};

struct PlyHeader {
  std::string format;  // ascii, binary_little_endian or binary_big_endian
  std::vector<PlyElement> elements;
  std::vector<std::string> affordance_comments;  // the text after "comment affordance"
};

// Stage 1: the header, up to and including end_header.
PlyHeader ReadPlyHeader(PlyText& text) {
  std::string line;
  if (!text.NextLine(&line) || line != "ply") {
    throw InputError(text.path(), "", "not a PLY file (expected 'ply' on the first line)");
  }
  PlyHeader header;
  bool header_done = false;
  while (text.NextLine(&line)) {
    std::istringstream words(line);
    std::string keyword;
    words >> keyword;
    if (keyword.empty()) continue;
    if (keyword == "end_header") {
      header_done = true;
      break;
    } else if (keyword == "format") {
      std::string version;
      words >> header.format >> version;
      if (header.format != "ascii" && header.format != "binary_little_endian" &&
          header.format != "binary_big_endian") {
        throw text.Fail("unknown format '" + header.format +
                        "'; expected ascii, binary_little_endian or binary_big_endian");
      }
    } else if (keyword == "comment" || keyword == "obj_info") {
      std::string tag;
      words >> tag;
      if (keyword == "comment" && tag == "affordance") {
        header.affordance_comments.push_back(line.substr(line.find("affordance") + 10));
      }
    } else if (keyword == "element") {
      PlyElement element;
      long long count = -1;
      words >> element.name >> count;
      if (element.name.empty() || !words || count < 0) {
        throw text.Fail("bad element line '" + line + "'; expected 'element <name> <count>'");
      }
      element.count = static_cast<size_t>(count);
      header.elements.push_back(element);
    } else if (keyword == "property") {
      if (header.elements.empty()) throw text.Fail("property before any element");
      PlyProperty property;
      std::string type;
      words >> type;
      if (type == "list") {
        std::string count_type, item_type;
        words >> count_type >> item_type >> property.name;
        property.is_list = true;
        if (!ParsePlyType(count_type, &property.count_type) ||
            !ParsePlyType(item_type, &property.type)) {
          throw text.Fail("unknown list property types in '" + line + "'");
        }
      } else {
        words >> property.name;
        if (!ParsePlyType(type, &property.type)) {
          throw text.Fail("unknown property type '" + type + "'");
        }
      }
      if (property.name.empty()) throw text.Fail("property without a name");
      header.elements.back().properties.push_back(property);
    } else {
      throw text.Fail("unexpected header keyword '" + keyword + "'");
    }
  }
  if (!header_done) throw InputError(text.path(), "header", "missing end_header");
  if (header.format.empty()) throw InputError(text.path(), "header", "missing format line");
  if (header.elements.empty() || header.elements.front().name != "vertex") {
    throw InputError(text.path(), "header", "expected 'element vertex' as the first element");
  }
  return header;
}

// Stage 2: the vertex element's columns by property name (x, y, z required; no lists).
std::map<std::string, int> VertexColumns(const std::string& path, const PlyElement& vertex,
                                         size_t max_points) {
  if (vertex.count > max_points) {
    throw InputError(path, "element vertex",
                     "has " + std::to_string(vertex.count) + " points; at most " +
                         std::to_string(max_points) + " allowed");
  }
  std::map<std::string, int> column;
  for (size_t i = 0; i < vertex.properties.size(); ++i) {
    if (vertex.properties[i].is_list) {
      throw InputError(path, "element vertex",
                       "list property '" + vertex.properties[i].name + "' is not supported");
    }
    column[vertex.properties[i].name] = static_cast<int>(i);
  }
  for (const char* axis : {"x", "y", "z"}) {
    if (!column.count(axis)) {
      throw InputError(path, "element vertex", std::string("missing property '") + axis + "'");
    }
  }
  return column;
}

// Stage 3: the affordance columns: from our comments if present, else every uchar property
// that is not a coordinate or colour (region = grasp region, text = property name).
std::vector<AffordanceColumns> FindAffordanceColumns(const std::string& path,
                                                     const PlyHeader& header,
                                                     const std::map<std::string, int>& column) {
  const PlyElement& vertex = header.elements.front();
  std::vector<AffordanceColumns> affordance_columns;
  for (const std::string& comment : header.affordance_comments) {
    std::istringstream words(comment);
    AffordanceColumns a;
    std::string region, grasp;
    int grasp_type = -1;
    words >> region >> grasp >> grasp_type;
    std::string text;
    std::getline(words, text);
    const size_t first = text.find_first_not_of(' ');
    text = first == std::string::npos ? "" : text.substr(first);
    if (region.empty() || grasp.empty() || (grasp_type != 0 && grasp_type != 1) || text.empty()) {
      throw InputError(
          path, "comment affordance",
          "expected '<region property> <grasp property> <0|1> <text>', got '" + comment + "'");
    }
    if (!column.count(region) || !column.count(grasp)) {
      throw InputError(path, "comment affordance",
                       "names properties '" + region + "'/'" + grasp +
                           "' that the vertex element does not have");
    }
    a.text = text;
    a.grasp_type = grasp_type == 1;
    a.region_column = column.at(region);
    a.grasp_column = column.at(grasp);
    affordance_columns.push_back(a);
  }
  if (header.affordance_comments.empty()) {
    static const std::set<std::string> kNotLabels = {"red", "green", "blue", "alpha",
                                                     "r",   "g",     "b",    "a"};
    for (size_t i = 0; i < vertex.properties.size(); ++i) {
      const PlyProperty& p = vertex.properties[i];
      if (p.type != PlyType::kUint8 || kNotLabels.count(p.name)) continue;
      AffordanceColumns a;
      a.text = p.name;
      a.region_column = a.grasp_column = static_cast<int>(i);
      affordance_columns.push_back(a);
    }
  }
  return affordance_columns;
}

// Stage 4: the vertex rows (binary or ASCII) into points, normals and labels.
LabelledCloud ReadVertices(PlyText& text, const PlyHeader& header,
                           const std::map<std::string, int>& column,
                           const std::vector<AffordanceColumns>& affordance_columns) {
  const std::string& path = text.path();
  const PlyElement& vertex = header.elements.front();
  const bool has_normals = column.count("nx") && column.count("ny") && column.count("nz");
  const size_t n_props = vertex.properties.size();
  std::vector<double> row(n_props);
  const bool binary = header.format != "ascii";
  const bool big_endian = header.format == "binary_big_endian";
  size_t stride = 0;
  std::vector<size_t> offsets(n_props);
  for (size_t i = 0; i < n_props; ++i) {
    offsets[i] = stride;
    stride += PlyTypeSize(vertex.properties[i].type);
  }
  // Check the data can be there before allocating for it: a short header must not make us
  // allocate gigabytes. ASCII needs at least a digit and a separator per value.
  const std::string& data = text.data();
  const size_t body = std::min(text.pos(), data.size());
  const size_t remaining = data.size() - body;
  if (binary && remaining < stride * vertex.count) {
    throw InputError(path, "element vertex",
                     "truncated: expected " + std::to_string(vertex.count) + " vertices of " +
                         std::to_string(stride) + " bytes after the header");
  }
  if (!binary && remaining + 1 < 2 * n_props * vertex.count) {
    throw InputError(path, "element vertex",
                     "truncated: expected " + std::to_string(vertex.count) + " vertex lines of " +
                         std::to_string(n_props) + " values after the header");
  }
  LabelledCloud cloud;
  cloud.points.resize(vertex.count);
  if (has_normals) cloud.normals.resize(vertex.count);
  for (const auto& a : affordance_columns) {
    AffordanceLabels labels;
    labels.text = a.text;
    labels.grasp_type = a.grasp_type;
    labels.region.resize(vertex.count);
    labels.grasp_region.resize(vertex.count);
    cloud.affordances.push_back(std::move(labels));
  }
  const int ix = column.at("x"), iy = column.at("y"), iz = column.at("z");
  std::string line;
  for (size_t v = 0; v < vertex.count; ++v) {
    if (binary) {
      const auto* base = reinterpret_cast<const unsigned char*>(data.data() + body + v * stride);
      for (size_t i = 0; i < n_props; ++i) {
        row[i] = DecodeBinary(base + offsets[i], vertex.properties[i].type, big_endian);
      }
    } else {
      if (!text.NextLine(&line)) {
        throw InputError(path, "element vertex",
                         "truncated: expected " + std::to_string(vertex.count) +
                             " vertex lines, got " + std::to_string(v));
      }
      std::istringstream words(line);
      for (size_t i = 0; i < n_props; ++i) {
        std::string token;
        if (!(words >> token)) {
          throw text.Fail("expected " + std::to_string(n_props) + " values on vertex line");
        }
        char* end = nullptr;
        row[i] = std::strtod(token.c_str(), &end);
        if (end == token.c_str() || *end != '\0') {
          throw text.Fail("'" + token + "' is not a number");
        }
      }
    }
    // Checked after the cast: a double beyond float range (1e300) becomes inf.
    const Eigen::Vector3f p = Eigen::Vector3d(row[ix], row[iy], row[iz]).cast<float>();
    if (!p.allFinite()) {
      throw InputError(path, "vertex " + std::to_string(v),
                       "non-finite coordinates (NaN, Inf or beyond float range)");
    }
    cloud.points[v] = p;
    if (has_normals) {
      const Eigen::Vector3f n =
          Eigen::Vector3d(row[column.at("nx")], row[column.at("ny")], row[column.at("nz")])
              .cast<float>();
      if (!n.allFinite()) {
        throw InputError(path, "vertex " + std::to_string(v),
                         "non-finite normal (NaN, Inf or beyond float range)");
      }
      cloud.normals[v] = n;
    }
    for (size_t k = 0; k < affordance_columns.size(); ++k) {
      const double r = row[affordance_columns[k].region_column];
      const double g = row[affordance_columns[k].grasp_column];
      if ((r != 0.0 && r != 1.0) || (g != 0.0 && g != 1.0)) {
        throw InputError(path, "vertex " + std::to_string(v),
                         "label of '" + affordance_columns[k].text + "' is not 0 or 1");
      }
      cloud.affordances[k].region[v] = static_cast<uint8_t>(r);
      cloud.affordances[k].grasp_region[v] = static_cast<uint8_t>(g);
    }
  }
  return cloud;
}

}  // namespace

LabelledCloud ReadCloudPly(const std::string& path, size_t max_points) {
  PlyText text(path, ReadFileOrThrow(path));
  const PlyHeader header = ReadPlyHeader(text);
  const std::map<std::string, int> column =
      VertexColumns(path, header.elements.front(), max_points);
  return ReadVertices(text, header, column, FindAffordanceColumns(path, header, column));
}

}  // namespace affordbench
