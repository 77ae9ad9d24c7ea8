// A restricted unpickler: reads Python pickles (protocols 0-5) of plain data and numpy arrays
// into a small value tree, and nothing else. A pickle is a program for a stack machine that may
// import and call any Python callable; this reader is a parser only. It knows the opcodes that
// Python writes for None/bool/int/float/str/bytes/list/tuple/dict, memo and frame opcodes, and
// the handful of globals numpy needs to rebuild arrays:
//
//   numpy.core.multiarray._reconstruct   numpy._core.multiarray._reconstruct   (numpy >= 2)
//   numpy.core.multiarray.scalar         numpy._core.multiarray.scalar
//   numpy.core.numeric._frombuffer       numpy._core.numeric._frombuffer       (protocol 5)
//   numpy.ndarray   numpy.dtype   _codecs.encode (protocol <= 2 bytes)
//   builtins.bytes / builtins.bytearray (and their Python 2 spelling __builtin__.*)
//
// Those are recognised by name and *interpreted* (an array is assembled from its declared
// shape, dtype and raw bytes); nothing is ever imported or called. Any other global
// (os.system, builtins.eval, subprocess.Popen, ...) is an InputError naming the file and the
// global. Arrays: dtypes bool, uint8, int32, int64, float32, float64; little-endian (or
// byte-order-free); C or Fortran order (Fortran data is reordered to C order on load).
//
// Hostile input is expected: every length is checked against the remaining bytes before
// anything is allocated, the stack, mark stack, memo and nesting depth are bounded, the
// total bytes materialised are bounded, and the finished tree is checked to be acyclic, so
// consumers may recurse over it safely (depth <= Limits::max_depth).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace affordbench::pickle {

enum class DType { kBool, kUint8, kInt32, kInt64, kFloat32, kFloat64 };

const char* DTypeName(DType dtype);  // "bool", "uint8", "int32", "int64", "float32", "float64"
size_t DTypeSize(DType dtype);

// A numpy array, always stored little-endian in C (row-major) order.
struct NdArray {
  DType dtype = DType::kFloat64;
  std::vector<int64_t> shape;  // () for a 0-d array (numpy scalar)
  std::string data;            // numel() * DTypeSize(dtype) bytes

  int64_t numel() const;
  // Element `flat_index` (C order) converted to double (bool -> 0/1).
  double At(size_t flat_index) const;
  // "float32 (2048, 3)".
  std::string Describe() const;
};

enum class Kind {
  kNone,
  kBool,
  kInt,
  kFloat,
  kStr,    // text, valid UTF-8
  kBytes,  // bytes, bytearray, and Python 2 `str`
  kList,
  kTuple,
  kDict,
  kNdarray,
  kGlobal,  // a reference to one of the allowed numpy/builtin callables (never called)
  kDtype,   // a numpy.dtype object
};

const char* KindName(Kind kind);  // "None", "bool", "int", ..., "numpy.ndarray"

class Value {
 public:
  Kind kind() const { return kind_; }
  bool Is(Kind kind) const { return kind_ == kind; }
  bool IsNumber() const {
    return kind_ == Kind::kBool || kind_ == Kind::kInt || kind_ == Kind::kFloat;
  }
  bool IsSequence() const { return kind_ == Kind::kList || kind_ == Kind::kTuple; }
  // Text for str, the raw bytes for bytes (e.g. Python 2 str keys).
  bool IsStringLike() const { return kind_ == Kind::kStr || kind_ == Kind::kBytes; }

  bool bool_value() const { return int_ != 0; }      // kBool
  int64_t int_value() const { return int_; }         // kBool or kInt
  double number() const;                             // kBool, kInt or kFloat
  const std::string& text() const { return text_; }  // kStr, kBytes, kGlobal ("module.name")
  const std::vector<const Value*>& items() const { return items_; }  // kList, kTuple
  const std::vector<std::pair<const Value*, const Value*>>& dict_items() const {
    return dict_items_;
  }                                                 // kDict, in insertion order
  const NdArray& array() const { return *array_; }  // kNdarray only

  // Dict lookup by a str key (a bytes key with the same bytes also matches, as Python 2 pickles
  // store str keys as bytes). nullptr if absent or not a dict.
  const Value* Find(std::string_view key) const;

  // Short description for error messages: "list of 3", "str 'abc'", "float32 (2048, 3)".
  std::string Describe() const;

 private:
  friend class Parser;
  Kind kind_ = Kind::kNone;
  int64_t int_ = 0;
  double float_ = 0.0;
  std::string text_;
  std::vector<const Value*> items_;
  std::vector<std::pair<const Value*, const Value*>> dict_items_;
  std::unique_ptr<NdArray> array_;
  // Parser bookkeeping.
  int global_id_ = -1;             // kGlobal: which callable
  int dtype_ = -1;                 // kDtype: DType, once known
  bool dtype_big_endian_ = false;  // kDtype: '>' seen in the BUILD state
  bool array_pending_ = false;     // kNdarray made by _reconstruct, awaiting BUILD
  uint32_t depth_ = 0;             // nesting depth estimate (exact for tuples); leaves 0
  uint8_t visit_ = 0;              // acyclicity check: 0 new, 1 on the path, 2 done
};

// A parsed pickle: owns every value. Values may be shared (memo references), never cyclic.
class Document {
 public:
  const Value& root() const { return *root_; }
  size_t value_count() const { return values_.size(); }

 private:
  friend class Parser;
  std::vector<std::unique_ptr<Value>> values_;
  const Value* root_ = nullptr;
};

struct Limits {
  uint32_t max_depth = 64;               // container nesting
  size_t max_stack = 1u << 20;           // stack entries
  size_t max_marks = 4096;               // open MARKs
  int max_ndim = 32;                     // numpy's own limit (NPY_MAXDIMS)
  uint64_t max_file_bytes = 1ull << 30;  // ParseFile refuses larger files
  // Bytes of str/bytes/array data created while parsing; 0 = 4 x input size + 64 MiB. Stops
  // memo tricks that turn a small file into gigabytes of copies.
  uint64_t max_materialised_bytes = 0;
};

// Parses a whole pickle held in memory. `source` names it in errors (normally the file path).
// Throws InputError(source, "byte <offset>", ...) on anything unexpected.
Document Parse(std::string_view bytes, const std::string& source, const Limits& limits = {});

// Reads and parses a file.
Document ParseFile(const std::string& path, const Limits& limits = {});

}  // namespace affordbench::pickle
