// PLY reader (ascii, binary little/big endian). Why not assimp for PLY: assimp 5.2 skips
// whitespace bytes after `end_header`, so a binary PLY whose first coordinate byte happens to
// be 0x09-0x0D or 0x20 (e.g. x = 0.08f, bytes 0a d7 a3 3d) is read shifted and rejected or,
// worse, misread. Reading it ourselves also lets us bound every allocation by the file size.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <sstream>

#include "affordbench/core/error.h"
#include "affordbench/core/files.h"
#include "objects_internal.h"

namespace affordbench {
namespace objects_internal {
namespace {

enum class Format { kAscii, kBinaryLittle, kBinaryBig };

// Quoted file content in messages stays short and printable.
std::string Quote(const std::string& text) {
  std::string out = text.substr(0, 60);
  for (char& c : out) {
    if (!std::isprint(static_cast<unsigned char>(c))) c = '?';
  }
  return "'" + out + (text.size() > 60 ? "...'" : "'");
}

enum class Type { kInvalid, kI8, kU8, kI16, kU16, kI32, kU32, kF32, kF64 };

Type ParseType(const std::string& t) {
  if (t == "char" || t == "int8") return Type::kI8;
  if (t == "uchar" || t == "uint8") return Type::kU8;
  if (t == "short" || t == "int16") return Type::kI16;
  if (t == "ushort" || t == "uint16") return Type::kU16;
  if (t == "int" || t == "int32") return Type::kI32;
  if (t == "uint" || t == "uint32") return Type::kU32;
  if (t == "float" || t == "float32") return Type::kF32;
  if (t == "double" || t == "float64") return Type::kF64;
  return Type::kInvalid;
}

int TypeSize(Type type) {
  switch (type) {
    case Type::kI8:
    case Type::kU8:
      return 1;
    case Type::kI16:
    case Type::kU16:
      return 2;
    case Type::kI32:
    case Type::kU32:
    case Type::kF32:
      return 4;
    case Type::kF64:
      return 8;
    default:
      return 0;
  }
}

struct Property {
  std::string name;
  Type type = Type::kInvalid;        // scalar type, or the item type of a list
  Type count_type = Type::kInvalid;  // kInvalid unless a list
  bool is_list() const { return count_type != Type::kInvalid; }
};

struct Element {
  std::string name;
  uint64_t count = 0;
  std::vector<Property> properties;
};

class BodyReader {
 public:
  BodyReader(const std::string& path, const std::string& data, size_t start, Format format)
      : path_(path), data_(data), pos_(start), format_(format) {}

  // `element` and `item` name the place in errors.
  double Read(Type type, const std::string& element, uint64_t item) {
    if (format_ == Format::kAscii) return ReadAscii(element, item);
    const int size = TypeSize(type);
    if (pos_ + size > data_.size()) {
      throw InputError(path_, Where(element, item), "the file ends early (truncated binary PLY)");
    }
    unsigned char bytes[8];
    std::memcpy(bytes, data_.data() + pos_, size);
    pos_ += size;
    if (format_ == Format::kBinaryBig) std::reverse(bytes, bytes + size);
    return Decode(type, bytes);
  }

  size_t remaining() const { return data_.size() - std::min(pos_, data_.size()); }

 private:
  static double Decode(Type t, const unsigned char* b) {
    auto as = [&](auto value) {
      std::memcpy(&value, b, sizeof(value));
      return static_cast<double>(value);
    };
    switch (t) {
      case Type::kI8:
        return as(int8_t{});
      case Type::kU8:
        return as(uint8_t{});
      case Type::kI16:
        return as(int16_t{});
      case Type::kU16:
        return as(uint16_t{});
      case Type::kI32:
        return as(int32_t{});
      case Type::kU32:
        return as(uint32_t{});
      case Type::kF32:
        return as(float{});
      default:
        return as(double{});
    }
  }

  static std::string Where(const std::string& element, uint64_t item) {
    return element + " " + std::to_string(item);
  }

  double ReadAscii(const std::string& element, uint64_t item) {
    while (pos_ < data_.size() && std::isspace(static_cast<unsigned char>(data_[pos_]))) ++pos_;
    if (pos_ >= data_.size()) {
      throw InputError(path_, Where(element, item),
                       "the file ends early (fewer values than the header says)");
    }
    const size_t begin = pos_;
    while (pos_ < data_.size() && !std::isspace(static_cast<unsigned char>(data_[pos_]))) ++pos_;
    const std::string token = data_.substr(begin, pos_ - begin);
    char* end = nullptr;
    const double value = std::strtod(token.c_str(), &end);
    if (end == token.c_str() || *end != '\0') {
      throw InputError(path_, Where(element, item), "expected a number, got " + Quote(token));
    }
    return value;
  }

  const std::string& path_;
  const std::string& data_;
  size_t pos_;
  Format format_;
};

}  // namespace

std::vector<PartMesh> ReadPly(const std::string& path) {
  const std::string data = ReadFileOrThrow(path);
  const size_t end_header = data.find("end_header");
  if (data.compare(0, 3, "ply") != 0 || end_header == std::string::npos) {
    throw InputError(path, "header", "not a PLY file (expected 'ply' ... 'end_header')");
  }
  const size_t body = data.find('\n', end_header);
  if (body == std::string::npos) throw InputError(path, "header", "no data after end_header");

  std::istringstream header(data.substr(0, end_header));
  std::string line;
  Format format = Format::kAscii;
  bool have_format = false;
  std::vector<Element> elements;
  int line_number = 0;
  while (std::getline(header, line)) {
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream words(line);
    std::string word;
    words >> word;
    const std::string where = "header line " + std::to_string(line_number);
    if (word == "format") {
      std::string f;
      words >> f;
      have_format = true;
      if (f == "ascii") {
        format = Format::kAscii;
      } else if (f == "binary_little_endian") {
        format = Format::kBinaryLittle;
      } else if (f == "binary_big_endian") {
        format = Format::kBinaryBig;
      } else {
        throw InputError(path, where, "unknown PLY format " + Quote(f));
      }
    } else if (word == "element") {
      Element e;
      long double count = -1;
      words >> e.name >> count;
      if (!words || count < 0 || count > 1e15 || count != std::floor(count)) {
        throw InputError(path, where, "bad element line " + Quote(line));
      }
      e.count = static_cast<uint64_t>(count);
      elements.push_back(e);
    } else if (word == "property") {
      if (elements.empty()) throw InputError(path, where, "property before any element");
      Property p;
      std::string type, count_type, item_type;
      words >> type;
      bool bad_list = false;
      if (type == "list") {
        words >> count_type >> item_type;
        p.count_type = ParseType(count_type);
        p.type = ParseType(item_type);
        bad_list = p.count_type == Type::kInvalid;
      } else {
        p.type = ParseType(type);
      }
      words >> p.name;
      if (!words || p.type == Type::kInvalid || bad_list) {
        throw InputError(path, where, "bad property line " + Quote(line));
      }
      elements.back().properties.push_back(p);
    }
  }
  if (!have_format) throw InputError(path, "header", "missing 'format' line");

  // Every element must fit in what follows the header: binary sizes are exact for scalars
  // (a list needs at least its count plus three items); ASCII needs >= 2 bytes per value.
  // This rejects a header promising 10^7 faces before anything is allocated for them.
  const uint64_t available = data.size() - body - 1;
  uint64_t needed = 0;
  for (const Element& e : elements) {
    uint64_t per = 0;
    for (const Property& p : e.properties) {
      if (format == Format::kAscii) {
        per += p.is_list() ? 8 : 2;
      } else {
        per += p.is_list() ? TypeSize(p.count_type) + 3 * TypeSize(p.type) : TypeSize(p.type);
      }
    }
    needed += e.count * std::max<uint64_t>(per, 1);
  }
  if (needed > available + 1) {
    throw InputError(path, "header",
                     "declares elements needing at least " + std::to_string(needed) +
                         " bytes but the file holds only " + std::to_string(available) +
                         " after the header (truncated or corrupt)");
  }

  PartMesh part;
  part.name = "ply";
  BodyReader reader(path, data, body + 1, format);
  size_t n_vertices = 0;
  bool have_faces = false;
  for (const Element& e : elements) {
    const bool is_vertex = e.name == "vertex";
    const bool is_face = e.name == "face";
    int ix = -1, iy = -1, iz = -1, indices = -1;
    for (size_t k = 0; k < e.properties.size(); ++k) {
      const std::string& n = e.properties[k].name;
      if (n == "x") ix = int(k);
      if (n == "y") iy = int(k);
      if (n == "z") iz = int(k);
      if ((n == "vertex_indices" || n == "vertex_index") && e.properties[k].is_list()) {
        indices = int(k);
      }
    }
    if (is_vertex && (ix < 0 || iy < 0 || iz < 0)) {
      throw InputError(path, "element vertex", "needs properties x, y and z");
    }
    if (is_face && indices < 0) {
      throw InputError(path, "element face", "needs a list property vertex_indices");
    }
    if (is_vertex) part.mesh.vertices.reserve(std::min<uint64_t>(e.count, available / 3));
    if (is_face) part.mesh.triangles.reserve(std::min<uint64_t>(e.count, available / 4));
    std::vector<double> polygon;
    for (uint64_t item = 0; item < e.count; ++item) {
      auto where = [&] { return e.name + " " + std::to_string(item); };
      Eigen::Vector3d v = Eigen::Vector3d::Zero();
      for (size_t k = 0; k < e.properties.size(); ++k) {
        const Property& p = e.properties[k];
        if (!p.is_list()) {
          const double value = reader.Read(p.type, e.name, item);
          if (int(k) == ix) v.x() = value;
          if (int(k) == iy) v.y() = value;
          if (int(k) == iz) v.z() = value;
          continue;
        }
        const double count = reader.Read(p.count_type, e.name, item);
        if (!(count >= 0) || count != std::floor(count) ||
            count > static_cast<double>(reader.remaining())) {
          throw InputError(path, where(), "bad list length");
        }
        polygon.clear();
        for (int m = 0; m < static_cast<int>(count); ++m) {
          polygon.push_back(reader.Read(p.type, e.name, item));
        }
        if (int(k) != indices) continue;
        for (double index : polygon) {
          if (!(index >= 0) || index >= static_cast<double>(n_vertices)) {
            throw InputError(path, where(), "vertex index out of range");
          }
        }
        for (size_t m = 1; m + 1 < polygon.size(); ++m) {
          part.mesh.triangles.emplace_back(int(polygon[0]), int(polygon[m]), int(polygon[m + 1]));
        }
      }
      if (is_vertex) {
        if (!v.allFinite()) {
          throw InputError(path, where(),
                           "coordinate is not finite (NaN/Inf); expected real numbers");
        }
        part.mesh.vertices.push_back(v);
      }
    }
    if (is_vertex) n_vertices = part.mesh.vertices.size();
    have_faces = have_faces || is_face;
  }
  if (!have_faces || part.mesh.triangles.empty()) {
    throw InputError(path, "",
                     "the PLY has no faces; expected a triangle mesh (point clouds "
                     "are not objects)");
  }
  std::vector<PartMesh> parts;
  parts.push_back(std::move(part));
  return parts;
}

}  // namespace objects_internal
}  // namespace affordbench
