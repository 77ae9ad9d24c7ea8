// Test support: writes Python pickles byte by byte the way CPython's pickle.Pickler and numpy
// write them (protocols 2-5), so tests can make their own fixtures without Python. Checked
// against Debian's python3 3.11 + numpy 1.24 output with pickletools.dis (see pickle_test.cpp
// for literal bytes captured from numpy).
//
// Memo use mirrors the pickler's: every str/bytes/tuple/list/dict/reduced object is memoized
// (BINPUT / LONG_BINPUT, or MEMOIZE from protocol 4), globals are reused by name, and a numpy
// dtype object is reused per type code, as numpy's dtype singletons are.
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace affordbench::testing {

// A Python value to pickle.
struct Py {
  enum class Type { kNone, kBool, kInt, kFloat, kStr, kBytes, kList, kTuple, kDict, kArray };
  Type type = Type::kNone;
  int64_t i = 0;
  double f = 0;
  std::string s;  // str (UTF-8) / bytes / array raw data
  std::vector<Py> items;
  std::vector<std::pair<Py, Py>> dict;
  std::string dtype_code;  // "f4", "f8", "i8", "i4", "u1", "b1"
  std::vector<int64_t> shape;
  bool fortran = false;

  static Py None() { return Py{}; }
  static Py Bool(bool b) {
    Py p;
    p.type = Type::kBool;
    p.i = b;
    return p;
  }
  static Py Int(int64_t v) {
    Py p;
    p.type = Type::kInt;
    p.i = v;
    return p;
  }
  static Py Float(double v) {
    Py p;
    p.type = Type::kFloat;
    p.f = v;
    return p;
  }
  static Py Str(std::string v) {
    Py p;
    p.type = Type::kStr;
    p.s = std::move(v);
    return p;
  }
  static Py Bytes(std::string v) {
    Py p;
    p.type = Type::kBytes;
    p.s = std::move(v);
    return p;
  }
  static Py List(std::vector<Py> v) {
    Py p;
    p.type = Type::kList;
    p.items = std::move(v);
    return p;
  }
  static Py Tuple(std::vector<Py> v) {
    Py p;
    p.type = Type::kTuple;
    p.items = std::move(v);
    return p;
  }
  static Py Dict(std::vector<std::pair<Py, Py>> v) {
    Py p;
    p.type = Type::kDict;
    p.dict = std::move(v);
    return p;
  }
  // An array from its raw little-endian bytes (already in the memory order `fortran` says).
  static Py Array(std::string code, std::vector<int64_t> shape, std::string raw,
                  bool fortran = false) {
    Py p;
    p.type = Type::kArray;
    p.dtype_code = std::move(code);
    p.shape = std::move(shape);
    p.s = std::move(raw);
    p.fortran = fortran;
    return p;
  }
  template <typename T>
  static Py ArrayOf(std::string code, std::vector<int64_t> shape, const std::vector<T>& values) {
    std::string raw(values.size() * sizeof(T), '\0');
    if (!values.empty()) std::memcpy(raw.data(), values.data(), raw.size());
    return Array(std::move(code), std::move(shape), std::move(raw));
  }
};

class PickleWriter {
 public:
  explicit PickleWriter(int protocol) : protocol_(protocol) {}

  std::string Dump(const Py& value) {
    body_.clear();
    memo_count_ = 0;
    globals_.clear();
    dtypes_.clear();
    strings_.clear();
    typecode_b_ = -1;
    Save(value);
    body_ += '.';
    std::string out;
    out += '\x80';
    out += static_cast<char>(protocol_);
    if (protocol_ >= 4) {
      out += '\x95';
      AppendLE(out, body_.size(), 8);  // one frame holding everything
    }
    return out + body_;
  }

 private:
  static void AppendLE(std::string& out, uint64_t v, int n) {
    for (int k = 0; k < n; ++k) out += static_cast<char>((v >> (8 * k)) & 0xFF);
  }

  int Memoize() {
    const int index = memo_count_++;
    if (protocol_ >= 4) {
      body_ += '\x94';
    } else if (index < 256) {
      body_ += 'q';
      body_ += static_cast<char>(index);
    } else {
      body_ += 'r';
      AppendLE(body_, static_cast<uint64_t>(index), 4);
    }
    return index;
  }
  void Get(int index) {
    if (index < 256) {
      body_ += 'h';
      body_ += static_cast<char>(index);
    } else {
      body_ += 'j';
      AppendLE(body_, static_cast<uint64_t>(index), 4);
    }
  }

  void SaveInt(int64_t v) {
    if (v >= 0 && v < 256) {
      body_ += 'K';
      body_ += static_cast<char>(v);
    } else if (v >= 0 && v < 65536) {
      body_ += 'M';
      AppendLE(body_, static_cast<uint64_t>(v), 2);
    } else if (v >= INT32_MIN && v <= INT32_MAX) {
      body_ += 'J';
      AppendLE(body_, static_cast<uint64_t>(static_cast<uint32_t>(static_cast<int32_t>(v))), 4);
    } else {
      body_ += '\x8a';
      body_ += '\x08';  // CPython writes the minimal length; 8 bytes is also valid LONG1
      AppendLE(body_, static_cast<uint64_t>(v), 8);
    }
  }
  void SaveStr(const std::string& utf8) {
    if (protocol_ >= 4 && utf8.size() < 256) {
      body_ += '\x8c';
      body_ += static_cast<char>(utf8.size());
    } else {
      body_ += 'X';
      AppendLE(body_, utf8.size(), 4);
    }
    body_ += utf8;
    Memoize();
  }
  // Protocol 2 carries bytes as _codecs.encode(<latin-1 text>, 'latin1').
  static std::string Latin1ToUtf8(const std::string& bytes) {
    std::string out;
    for (unsigned char c : bytes) {
      if (c < 0x80) {
        out += static_cast<char>(c);
      } else {
        out += static_cast<char>(0xC0 | (c >> 6));
        out += static_cast<char>(0x80 | (c & 0x3F));
      }
    }
    return out;
  }
  void SaveBytes(const std::string& bytes) {
    if (protocol_ < 3) {
      if (bytes.empty()) {
        SaveGlobal("__builtin__", "bytes");
        body_ += ')';
        body_ += 'R';
        Memoize();
        return;
      }
      SaveGlobal("_codecs", "encode");
      SaveStr(Latin1ToUtf8(bytes));
      SaveStrCached("latin1");
      body_ += '\x86';
      Memoize();
      body_ += 'R';
      Memoize();
      return;
    }
    if (bytes.size() < 256) {
      body_ += 'C';
      body_ += static_cast<char>(bytes.size());
    } else {
      body_ += 'B';
      AppendLE(body_, bytes.size(), 4);
    }
    body_ += bytes;
    Memoize();
  }
  void SaveStrCached(const std::string& s) {
    auto it = strings_.find(s);
    if (it != strings_.end()) return Get(it->second);
    SaveStr(s);
    strings_[s] = memo_count_ - 1;
  }
  void SaveGlobal(const std::string& module, const std::string& name) {
    const std::string key = module + "." + name;
    auto it = globals_.find(key);
    if (it != globals_.end()) return Get(it->second);
    if (protocol_ >= 4) {
      SaveStrCached(module);
      SaveStrCached(name);
      body_ += '\x93';
    } else {
      body_ += 'c';
      body_ += module + "\n" + name + "\n";
    }
    globals_[key] = Memoize();
  }
  void SaveTuple(const std::vector<Py>& items) {
    if (items.empty()) {
      body_ += ')';
      return;
    }
    if (items.size() <= 3) {
      for (const Py& item : items) Save(item);
      body_ += static_cast<char>(0x85 + items.size() - 1);
    } else {
      body_ += '(';
      for (const Py& item : items) Save(item);
      body_ += 't';
    }
    Memoize();
  }
  void SaveShape(const std::vector<int64_t>& shape) {
    std::vector<Py> dims;
    for (int64_t d : shape) dims.push_back(Py::Int(d));
    SaveTuple(dims);
  }
  void SaveDtype(const std::string& code) {
    auto it = dtypes_.find(code);
    if (it != dtypes_.end()) return Get(it->second);
    SaveGlobal("numpy", "dtype");
    SaveStr(code);
    body_ += '\x89';  // align=False
    body_ += '\x88';  // copy=True
    body_ += '\x87';
    Memoize();
    body_ += 'R';
    const int index = Memoize();
    const bool one_byte = code == "u1" || code == "b1";
    body_ += '(';
    SaveInt(3);
    SaveStrCached(one_byte ? "|" : "<");
    body_ += "NNN";
    SaveInt(-1);
    SaveInt(-1);
    SaveInt(0);
    body_ += 't';
    Memoize();
    body_ += 'b';
    dtypes_[code] = index;
  }
  void SaveArray(const Py& a) {
    if (protocol_ >= 5) {
      SaveGlobal("numpy.core.numeric", "_frombuffer");
      body_ += '(';
      body_ += '\x96';
      AppendLE(body_, a.s.size(), 8);
      body_ += a.s;
      Memoize();
      SaveDtype(a.dtype_code);
      SaveShape(a.shape);
      SaveStrCached(a.fortran ? "F" : "C");
      body_ += 't';
      Memoize();
      body_ += 'R';
      Memoize();
      return;
    }
    SaveGlobal("numpy.core.multiarray", "_reconstruct");
    SaveGlobal("numpy", "ndarray");
    SaveInt(0);
    body_ += '\x85';
    Memoize();
    if (typecode_b_ >= 0) {
      Get(typecode_b_);
    } else {
      SaveBytes("b");
      typecode_b_ = memo_count_ - 1;
    }
    body_ += '\x87';
    Memoize();
    body_ += 'R';
    Memoize();
    body_ += '(';
    SaveInt(1);
    SaveShape(a.shape);
    SaveDtype(a.dtype_code);
    body_ += a.fortran ? '\x88' : '\x89';
    SaveBytes(a.s);
    body_ += 't';
    Memoize();
    body_ += 'b';
  }

  void Save(const Py& v) {
    switch (v.type) {
      case Py::Type::kNone:
        body_ += 'N';
        return;
      case Py::Type::kBool:
        body_ += v.i ? '\x88' : '\x89';
        return;
      case Py::Type::kInt:
        SaveInt(v.i);
        return;
      case Py::Type::kFloat: {
        uint64_t bits;
        std::memcpy(&bits, &v.f, 8);
        body_ += 'G';
        for (int k = 7; k >= 0; --k) body_ += static_cast<char>((bits >> (8 * k)) & 0xFF);
        return;
      }
      case Py::Type::kStr:
        SaveStr(v.s);
        return;
      case Py::Type::kBytes:
        SaveBytes(v.s);
        return;
      case Py::Type::kTuple:
        SaveTuple(v.items);
        return;
      case Py::Type::kList:
        body_ += ']';
        Memoize();
        for (size_t start = 0; start < v.items.size(); start += 1000) {  // CPython batches
          const size_t end = std::min(v.items.size(), start + 1000);
          if (end - start == 1) {
            Save(v.items[start]);
            body_ += 'a';
          } else {
            body_ += '(';
            for (size_t k = start; k < end; ++k) Save(v.items[k]);
            body_ += 'e';
          }
        }
        return;
      case Py::Type::kDict:
        body_ += '}';
        Memoize();
        if (v.dict.size() == 1) {
          Save(v.dict[0].first);
          Save(v.dict[0].second);
          body_ += 's';
        } else if (!v.dict.empty()) {
          body_ += '(';
          for (const auto& [k, val] : v.dict) {
            Save(k);
            Save(val);
          }
          body_ += 'u';
        }
        return;
      case Py::Type::kArray:
        SaveArray(v);
        return;
    }
  }

  int protocol_;
  std::string body_;
  int memo_count_ = 0;
  int typecode_b_ = -1;
  std::map<std::string, int> globals_;
  std::map<std::string, int> dtypes_;
  std::map<std::string, int> strings_;
};

inline std::string DumpPickle(const Py& value, int protocol) {
  return PickleWriter(protocol).Dump(value);
}

}  // namespace affordbench::testing
