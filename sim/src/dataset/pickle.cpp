// The restricted unpickler (see pickle.h). Opcode semantics follow CPython's Lib/pickle.py
// (_Unpickler) and numpy's ndarray/dtype __reduce__/__setstate__, re-implemented as a parser:
// callables are recognised by name and interpreted, never run.
#include "pickle.h"

#include <sys/stat.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cstring>
#include <fstream>
#include <limits>
#include <unordered_map>

#include "affordbench/core/error.h"

namespace affordbench::pickle {

const char* DTypeName(DType dtype) {
  switch (dtype) {
    case DType::kBool:
      return "bool";
    case DType::kUint8:
      return "uint8";
    case DType::kInt32:
      return "int32";
    case DType::kInt64:
      return "int64";
    case DType::kFloat32:
      return "float32";
    case DType::kFloat64:
      return "float64";
  }
  return "?";
}

size_t DTypeSize(DType dtype) {
  switch (dtype) {
    case DType::kBool:
    case DType::kUint8:
      return 1;
    case DType::kInt32:
    case DType::kFloat32:
      return 4;
    case DType::kInt64:
    case DType::kFloat64:
      return 8;
  }
  return 1;
}

int64_t NdArray::numel() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;  // validated on construction: no overflow
  return n;
}

double NdArray::At(size_t i) const {
  const char* p = data.data() + i * DTypeSize(dtype);
  switch (dtype) {
    case DType::kBool:
      return *p != 0 ? 1.0 : 0.0;
    case DType::kUint8:
      return static_cast<double>(static_cast<uint8_t>(*p));
    case DType::kInt32: {
      int32_t v;
      std::memcpy(&v, p, 4);
      return v;
    }
    case DType::kInt64: {
      int64_t v;
      std::memcpy(&v, p, 8);
      return static_cast<double>(v);
    }
    case DType::kFloat32: {
      float v;
      std::memcpy(&v, p, 4);
      return v;
    }
    case DType::kFloat64: {
      double v;
      std::memcpy(&v, p, 8);
      return v;
    }
  }
  return 0.0;
}

std::string NdArray::Describe() const {
  std::string s = std::string(DTypeName(dtype)) + " (";
  for (size_t i = 0; i < shape.size(); ++i) {
    if (i > 0) s += ", ";
    s += std::to_string(shape[i]);
  }
  if (shape.size() == 1) s += ",";
  return s + ")";
}

const char* KindName(Kind kind) {
  switch (kind) {
    case Kind::kNone:
      return "None";
    case Kind::kBool:
      return "bool";
    case Kind::kInt:
      return "int";
    case Kind::kFloat:
      return "float";
    case Kind::kStr:
      return "str";
    case Kind::kBytes:
      return "bytes";
    case Kind::kList:
      return "list";
    case Kind::kTuple:
      return "tuple";
    case Kind::kDict:
      return "dict";
    case Kind::kNdarray:
      return "numpy.ndarray";
    case Kind::kGlobal:
      return "global";
    case Kind::kDtype:
      return "numpy.dtype";
  }
  return "?";
}

namespace {

// Printable, bounded rendering of untrusted text for messages.
std::string Printable(std::string_view text, size_t max_chars = 60) {
  std::string out;
  for (size_t i = 0; i < text.size(); ++i) {
    if (out.size() >= max_chars) {
      out += "...";
      break;
    }
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (c >= 0x20 && c < 0x7f && c != '\\') {
      out += static_cast<char>(c);
    } else {
      static const char* kHex = "0123456789abcdef";
      out += "\\x";
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  return out;
}

}  // namespace

double Value::number() const { return kind_ == Kind::kFloat ? float_ : static_cast<double>(int_); }

const Value* Value::Find(std::string_view key) const {
  if (kind_ != Kind::kDict) return nullptr;
  // Last match wins, as later SETITEMs of an equal key replace earlier ones (the parser already
  // merges equal keys; a str and a bytes key can both be present in Python 3).
  const Value* found = nullptr;
  for (const auto& [k, v] : dict_items_) {
    if (k->IsStringLike() && k->text_ == key) {
      if (k->kind_ == Kind::kStr) return v;
      found = v;
    }
  }
  return found;
}

std::string Value::Describe() const {
  switch (kind_) {
    case Kind::kNone:
      return "None";
    case Kind::kBool:
      return int_ ? "True" : "False";
    case Kind::kInt:
      return "int " + std::to_string(int_);
    case Kind::kFloat:
      return "float " + std::to_string(float_);
    case Kind::kStr:
      return "str '" + Printable(text_) + "'";
    case Kind::kBytes:
      return "bytes of length " + std::to_string(text_.size());
    case Kind::kList:
      return "list of " + std::to_string(items_.size());
    case Kind::kTuple:
      return "tuple of " + std::to_string(items_.size());
    case Kind::kDict:
      return "dict of " + std::to_string(dict_items_.size());
    case Kind::kNdarray:
      return array_ ? "numpy.ndarray " + array_->Describe() : "numpy.ndarray";
    case Kind::kGlobal:
      return "global " + text_;
    case Kind::kDtype:
      return "numpy.dtype";
  }
  return "?";
}

namespace {

enum GlobalId {
  kReconstruct,
  kNdarrayType,
  kDtypeType,
  kFrombuffer,
  kScalar,
  kCodecsEncode,
  kBytesType,
  kBytearrayType,
};

struct AllowedGlobal {
  const char* module;
  const char* name;
  GlobalId id;
};

constexpr AllowedGlobal kAllowedGlobals[] = {
    {"numpy.core.multiarray", "_reconstruct", kReconstruct},
    {"numpy._core.multiarray", "_reconstruct", kReconstruct},
    {"numpy", "ndarray", kNdarrayType},
    {"numpy", "dtype", kDtypeType},
    {"numpy.core.numeric", "_frombuffer", kFrombuffer},
    {"numpy._core.numeric", "_frombuffer", kFrombuffer},
    {"numpy.core.multiarray", "scalar", kScalar},
    {"numpy._core.multiarray", "scalar", kScalar},
    {"_codecs", "encode", kCodecsEncode},
    {"builtins", "bytes", kBytesType},
    {"__builtin__", "bytes", kBytesType},
    {"builtins", "bytearray", kBytearrayType},
    {"__builtin__", "bytearray", kBytearrayType},
};

// Opcodes (CPython Lib/pickle.py): one list gives the enum and the names in messages.
#define AFFORDBENCH_PICKLE_OPCODES(X) \
  X(MARK, '(')                        \
  X(STOP, '.')                        \
  X(POP, '0')                         \
  X(POP_MARK, '1')                    \
  X(DUP, '2')                         \
  X(FLOAT, 'F')                       \
  X(INT, 'I')                         \
  X(BININT, 'J')                      \
  X(BININT1, 'K')                     \
  X(LONG, 'L')                        \
  X(BININT2, 'M')                     \
  X(NONE, 'N')                        \
  X(PERSID, 'P')                      \
  X(BINPERSID, 'Q')                   \
  X(REDUCE, 'R')                      \
  X(STRING, 'S')                      \
  X(BINSTRING, 'T')                   \
  X(SHORT_BINSTRING, 'U')             \
  X(UNICODE, 'V')                     \
  X(BINUNICODE, 'X')                  \
  X(APPEND, 'a')                      \
  X(BUILD, 'b')                       \
  X(GLOBAL, 'c')                      \
  X(DICT, 'd')                        \
  X(EMPTY_DICT, '}')                  \
  X(APPENDS, 'e')                     \
  X(GET, 'g')                         \
  X(BINGET, 'h')                      \
  X(INST, 'i')                        \
  X(LONG_BINGET, 'j')                 \
  X(LIST, 'l')                        \
  X(EMPTY_LIST, ']')                  \
  X(OBJ, 'o')                         \
  X(PUT, 'p')                         \
  X(BINPUT, 'q')                      \
  X(LONG_BINPUT, 'r')                 \
  X(SETITEM, 's')                     \
  X(TUPLE, 't')                       \
  X(EMPTY_TUPLE, ')')                 \
  X(SETITEMS, 'u')                    \
  X(BINFLOAT, 'G')                    \
  X(PROTO, 0x80)                      \
  X(NEWOBJ, 0x81)                     \
  X(EXT1, 0x82)                       \
  X(EXT2, 0x83)                       \
  X(EXT4, 0x84)                       \
  X(TUPLE1, 0x85)                     \
  X(TUPLE2, 0x86)                     \
  X(TUPLE3, 0x87)                     \
  X(NEWTRUE, 0x88)                    \
  X(NEWFALSE, 0x89)                   \
  X(LONG1, 0x8a)                      \
  X(LONG4, 0x8b)                      \
  X(BINBYTES, 'B')                    \
  X(SHORT_BINBYTES, 'C')              \
  X(SHORT_BINUNICODE, 0x8c)           \
  X(BINUNICODE8, 0x8d)                \
  X(BINBYTES8, 0x8e)                  \
  X(EMPTY_SET, 0x8f)                  \
  X(ADDITEMS, 0x90)                   \
  X(FROZENSET, 0x91)                  \
  X(NEWOBJ_EX, 0x92)                  \
  X(STACK_GLOBAL, 0x93)               \
  X(MEMOIZE, 0x94)                    \
  X(FRAME, 0x95)                      \
  X(BYTEARRAY8, 0x96)                 \
  X(NEXT_BUFFER, 0x97)                \
  X(READONLY_BUFFER, 0x98)

enum Op : uint8_t {
#define AFFORDBENCH_PICKLE_ENUM(name, value) name = value,
  AFFORDBENCH_PICKLE_OPCODES(AFFORDBENCH_PICKLE_ENUM)
#undef AFFORDBENCH_PICKLE_ENUM
};

const char* OpName(uint8_t op) {
  switch (op) {
#define AFFORDBENCH_PICKLE_NAME(name, value) \
  case name:                                 \
    return #name;
    AFFORDBENCH_PICKLE_OPCODES(AFFORDBENCH_PICKLE_NAME)
#undef AFFORDBENCH_PICKLE_NAME
  }
  return nullptr;
}

std::string AllowedGlobalList() {
  std::string s;
  for (const AllowedGlobal& g : kAllowedGlobals) {
    if (!s.empty()) s += ", ";
    s += std::string(g.module) + "." + g.name;
  }
  return s;
}

void AppendUtf8(uint32_t cp, std::string& out) {
  if (cp < 0x80) {
    out += static_cast<char>(cp);
  } else if (cp < 0x800) {
    out += static_cast<char>(0xC0 | (cp >> 6));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  } else if (cp < 0x10000) {
    out += static_cast<char>(0xE0 | (cp >> 12));
    out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  } else {
    out += static_cast<char>(0xF0 | (cp >> 18));
    out += static_cast<char>(0x80 | ((cp >> 12) & 0x3F));
    out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  }
}

// Decodes strict UTF-8 (no surrogates, no overlongs). Returns false on malformed input.
// If `code_points` is null, only validates.
bool DecodeUtf8(std::string_view s, std::vector<uint32_t>* code_points) {
  size_t i = 0;
  while (i < s.size()) {
    const uint8_t c = static_cast<uint8_t>(s[i]);
    uint32_t cp;
    size_t n;
    if (c < 0x80) {
      cp = c;
      n = 1;
    } else if (c >= 0xC2 && c <= 0xDF) {
      cp = c & 0x1F;
      n = 2;
    } else if (c >= 0xE0 && c <= 0xEF) {
      cp = c & 0x0F;
      n = 3;
    } else if (c >= 0xF0 && c <= 0xF4) {
      cp = c & 0x07;
      n = 4;
    } else {
      return false;
    }
    if (s.size() - i < n) return false;
    for (size_t k = 1; k < n; ++k) {
      const uint8_t cc = static_cast<uint8_t>(s[i + k]);
      if ((cc & 0xC0) != 0x80) return false;
      cp = (cp << 6) | (cc & 0x3F);
    }
    if ((n == 3 && cp < 0x800) || (n == 4 && (cp < 0x10000 || cp > 0x10FFFF)) ||
        (cp >= 0xD800 && cp <= 0xDFFF)) {
      return false;
    }
    if (code_points) code_points->push_back(cp);
    i += n;
  }
  return true;
}

bool ParseInt64(std::string_view text, int64_t& out) {
  if (!text.empty() && text.front() == '+') text.remove_prefix(1);
  if (text.empty()) return false;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), out);
  return ec == std::errc() && ptr == text.data() + text.size();
}

int HexDigit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

}  // namespace

// Friend of Value and Document (declared there), so it lives in the namespace proper.
class Parser {
  // Value::dtype_ codes beyond DType, for numpy string scalars (Value::int_ = characters).
  static constexpr int kDtypeUnicode = 100;
  static constexpr int kDtypeByteString = 101;

 public:
  Parser(std::string_view data, const std::string& source, const Limits& limits)
      : data_(data), source_(source), limits_(limits) {
    budget_ = limits_.max_materialised_bytes != 0
                  ? limits_.max_materialised_bytes
                  : 4 * static_cast<uint64_t>(data.size()) + (64ull << 20);
  }

  Document Run() {
    while (true) {
      if (pos_ >= data_.size()) {
        op_offset_ = pos_;
        op_ = 0;
        Fail("the stream ended before STOP: the pickle is truncated or not a pickle");
      }
      op_offset_ = pos_;
      op_ = static_cast<uint8_t>(data_[pos_++]);
      if (op_ == STOP) break;
      Step();
    }
    Value* result = Pop();
    if (!stack_.empty() || !marks_.empty()) {
      Fail("values left on the stack at STOP: malformed pickle");
    }
    CheckTree(result);
    doc_.root_ = result;
    return std::move(doc_);
  }

 private:
  [[noreturn]] void Fail(const std::string& problem) const {
    std::string where = "byte " + std::to_string(op_offset_);
    const char* name = op_ == 0 ? nullptr : OpName(op_);
    if (name) where += std::string(" (") + name + ")";
    throw InputError(source_, where, problem);
  }

  // ---- reading ----
  size_t Remaining() const { return data_.size() - pos_; }

  std::string_view ReadBytes(uint64_t n, const char* what = "data") {
    if (n > Remaining()) {
      Fail(std::string("declares ") + std::to_string(n) + " bytes of " + what + " but only " +
           std::to_string(Remaining()) + " remain: truncated or corrupt");
    }
    std::string_view out = data_.substr(pos_, static_cast<size_t>(n));
    pos_ += static_cast<size_t>(n);
    return out;
  }
  uint64_t ReadUintLE(int n) {
    std::string_view b = ReadBytes(n, "argument");
    uint64_t v = 0;
    for (int i = n - 1; i >= 0; --i) v = (v << 8) | static_cast<uint8_t>(b[i]);
    return v;
  }
  std::string_view ReadLine() {
    const size_t end = data_.find('\n', pos_);
    if (end == std::string_view::npos) Fail("argument line has no end: truncated");
    std::string_view line = data_.substr(pos_, end - pos_);
    pos_ = end + 1;
    return line;
  }
  uint64_t ReadLength(int n) {
    if (n == 4 && (op_ == BINSTRING)) {
      const int32_t len = static_cast<int32_t>(static_cast<uint32_t>(ReadUintLE(4)));
      if (len < 0) Fail("negative length " + std::to_string(len));
      return static_cast<uint64_t>(len);
    }
    return ReadUintLE(n);
  }

  // ---- values ----
  static bool IsContainer(Kind k) {
    return k == Kind::kList || k == Kind::kTuple || k == Kind::kDict;
  }
  Value* New(Kind kind) {
    auto v = std::make_unique<Value>();
    v->kind_ = kind;
    v->depth_ = IsContainer(kind) ? 1 : 0;
    Value* raw = v.get();
    doc_.values_.push_back(std::move(v));
    return raw;
  }
  void Charge(uint64_t bytes) {
    if (bytes > budget_ - std::min(budget_, materialised_)) {
      Fail("would create more than " + std::to_string(budget_) +
           " bytes of strings and arrays from a " + std::to_string(data_.size()) +
           "-byte pickle (memo amplification?)");
    }
    materialised_ += bytes;
  }
  Value* NewText(Kind kind, std::string text) {
    Charge(text.size());
    Value* v = New(kind);
    v->text_ = std::move(text);
    return v;
  }
  Value* NewStr(std::string_view utf8) {
    if (!DecodeUtf8(utf8, nullptr)) Fail("text is not valid UTF-8");
    return NewText(Kind::kStr, std::string(utf8));
  }
  Value* NewInt(int64_t v) {
    Value* out = New(Kind::kInt);
    out->int_ = v;
    return out;
  }
  Value* NewBool(bool b) {
    Value* out = New(Kind::kBool);
    out->int_ = b ? 1 : 0;
    return out;
  }

  // ---- stack ----
  size_t Floor() const { return marks_.empty() ? 0 : marks_.back(); }
  void Push(Value* v) {
    if (stack_.size() >= limits_.max_stack) {
      Fail("stack deeper than " + std::to_string(limits_.max_stack) + " entries");
    }
    stack_.push_back(v);
  }
  Value* Pop() {
    if (stack_.size() <= Floor()) Fail("stack underflow: no value to take");
    Value* v = stack_.back();
    stack_.pop_back();
    return v;
  }
  Value* Top() {
    if (stack_.size() <= Floor()) Fail("stack underflow: no value to use");
    return stack_.back();
  }
  std::vector<Value*> PopMark() {
    if (marks_.empty()) Fail("needs a MARK but none is open");
    const size_t start = marks_.back();
    marks_.pop_back();
    std::vector<Value*> items(stack_.begin() + static_cast<std::ptrdiff_t>(start), stack_.end());
    stack_.resize(start);
    return items;
  }

  // ---- depth ----
  void RaiseDepth(Value* container, const Value* child) {
    const uint32_t d = child->depth_ + 1;
    if (d > container->depth_) container->depth_ = d;
    if (container->depth_ > limits_.max_depth) {
      Fail("containers nested deeper than " + std::to_string(limits_.max_depth) + " levels");
    }
  }

  Value* MakeTuple(const std::vector<Value*>& items) {
    Value* t = New(Kind::kTuple);
    t->items_.assign(items.begin(), items.end());
    for (const Value* item : items) RaiseDepth(t, item);
    return t;
  }

  // ---- dict keys (Python equality: 1 == 1.0 == True) ----
  // A key is a canonical string. Tuples are interned: a tuple's key is "T<id>;" where equal
  // contents share an id, so tuples that repeat a shared tuple (t1 = (t0, t0), t2 = (t1, t1),
  // ...) cost linear, not exponential, work. Key bytes count against the byte budget.
  void AppendKey(const Value* v, std::string& key) {
    auto add = [this, &key](char tag, std::string_view body) {
      if (key.size() + body.size() + 24 > budget_ - std::min(budget_, materialised_)) {
        Fail("dict key larger than the remaining byte budget");
      }
      key += tag;
      key += std::to_string(body.size());
      key += ':';
      key.append(body.data(), body.size());
    };
    switch (v->kind_) {
      case Kind::kNone:
        add('N', "");
        return;
      case Kind::kBool:
      case Kind::kInt:
        add('i', std::to_string(v->int_));
        return;
      case Kind::kFloat: {
        const double f = v->float_;
        if (f == f && f >= -9.2e18 && f <= 9.2e18 &&
            f == static_cast<double>(static_cast<int64_t>(f))) {
          add('i', std::to_string(static_cast<int64_t>(f)));
        } else {
          uint64_t bits;
          std::memcpy(&bits, &f, 8);
          add('f', std::to_string(bits));
        }
        return;
      }
      case Kind::kStr:
        add('s', v->text_);
        return;
      case Kind::kBytes:
        add('b', v->text_);
        return;
      case Kind::kGlobal:
        add('g', v->text_);
        return;
      case Kind::kTuple: {
        auto cached = tuple_key_.find(v);
        if (cached == tuple_key_.end()) {
          // Tuples are immutable, so depth_ is exact and bounded: the recursion is bounded too.
          std::string inner;
          for (const Value* item : v->items_) AppendKey(item, inner);
          Charge(inner.size());
          auto interned = tuple_ids_.emplace(std::move(inner), tuple_ids_.size()).first;
          cached = tuple_key_.emplace(v, std::to_string(interned->second)).first;
        }
        add('T', cached->second);
        return;
      }
      default:
        Fail(std::string("unhashable dict key of type ") + KindName(v->kind_));
    }
  }
  void SetItem(Value* dict, Value* key, Value* value) {
    std::string k;
    AppendKey(key, k);
    Charge(k.size());
    auto& index = dict_index_[dict];
    auto [it, inserted] = index.emplace(std::move(k), dict->dict_items_.size());
    if (inserted) {
      dict->dict_items_.emplace_back(key, value);
    } else {
      dict->dict_items_[it->second].second = value;
    }
    RaiseDepth(dict, key);
    RaiseDepth(dict, value);
  }

  // ---- globals ----
  Value* MakeGlobal(std::string_view module, std::string_view name) {
    for (const AllowedGlobal& g : kAllowedGlobals) {
      if (module == g.module && name == g.name) {
        Value* v = NewText(Kind::kGlobal, std::string(module) + "." + std::string(name));
        v->global_id_ = g.id;
        return v;
      }
    }
    Fail("refuses global '" + Printable(module, 100) + "." + Printable(name, 100) +
         "': a pickle is a program, and this reader only accepts the numpy array globals (" +
         AllowedGlobalList() + "); nothing was imported or executed");
  }

  // ---- the numpy callables ----
  static bool IsLatin1Name(const Value* v) {
    if (!v->IsStringLike()) return false;
    std::string s = v->text_;
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) {
      return static_cast<char>(c == '_' ? '-' : std::tolower(c));
    });
    return s == "latin1" || s == "latin-1" || s == "iso-8859-1" || s == "iso8859-1" || s == "l1";
  }
  // str -> bytes with the latin-1 codec (how protocol <= 2 carries bytes).
  std::string Latin1Encode(const Value* text) {
    std::vector<uint32_t> cps;
    if (!DecodeUtf8(text->text_, &cps)) Fail("text is not valid UTF-8");
    std::string out;
    out.reserve(cps.size());
    for (uint32_t cp : cps) {
      if (cp > 0xFF) Fail("latin-1 encode of a character above U+00FF");
      out += static_cast<char>(cp);
    }
    return out;
  }

  const std::vector<const Value*>& TupleArgs(const Value* args, size_t min_n, size_t max_n,
                                             const char* callee) {
    if (!args->Is(Kind::kTuple)) {
      Fail(std::string(callee) + " arguments must be a tuple, got " + args->Describe());
    }
    if (args->items_.size() < min_n || args->items_.size() > max_n) {
      Fail(std::string(callee) + " takes " + std::to_string(min_n) +
           (max_n != min_n ? "-" + std::to_string(max_n) : "") + " arguments, got " +
           std::to_string(args->items_.size()));
    }
    return args->items_;
  }

  DType ArrayDtype(const Value* dtype) {
    if (!dtype->Is(Kind::kDtype)) Fail("expected a numpy.dtype, got " + dtype->Describe());
    if (dtype->dtype_ == kDtypeUnicode || dtype->dtype_ == kDtypeByteString) {
      Fail("numpy string arrays (dtype '" + Printable(dtype->text_) +
           "') are not supported, only numeric arrays and string scalars");
    }
    return static_cast<DType>(dtype->dtype_);
  }

  // numpy.str_ (UTF-32LE, NUL padded) or numpy.bytes_ (NUL padded) scalar -> str / bytes.
  Value* StringScalar(const Value* dtype, const Value* raw) {
    if (!raw->Is(Kind::kBytes)) Fail("numpy string scalar data must be bytes");
    const bool unicode = dtype->dtype_ == kDtypeUnicode;
    const uint64_t need = static_cast<uint64_t>(dtype->int_) * (unicode ? 4 : 1);
    if (raw->text_.size() != need) {
      Fail("numpy scalar of dtype '" + Printable(dtype->text_) + "' needs " + std::to_string(need) +
           " bytes, got " + std::to_string(raw->text_.size()));
    }
    if (!unicode) {
      std::string bytes = raw->text_;
      while (!bytes.empty() && bytes.back() == '\0') bytes.pop_back();
      return NewText(Kind::kBytes, std::move(bytes));
    }
    std::vector<uint32_t> cps;
    for (size_t i = 0; i < raw->text_.size(); i += 4) {
      uint32_t cp = 0;
      for (int k = 3; k >= 0; --k) cp = (cp << 8) | static_cast<uint8_t>(raw->text_[i + k]);
      if (cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) Fail("bad code point in numpy str");
      cps.push_back(cp);
    }
    while (!cps.empty() && cps.back() == 0) cps.pop_back();
    std::string utf8;
    for (uint32_t cp : cps) AppendUtf8(cp, utf8);
    return NewText(Kind::kStr, std::move(utf8));
  }

  std::vector<int64_t> Shape(const Value* shape) {
    std::vector<int64_t> out;
    if (shape->Is(Kind::kInt)) {
      out.push_back(shape->int_);
    } else if (shape->IsSequence()) {
      if (shape->items_.size() > static_cast<size_t>(limits_.max_ndim)) {
        Fail("array with " + std::to_string(shape->items_.size()) + " dimensions (at most " +
             std::to_string(limits_.max_ndim) + ")");
      }
      for (const Value* d : shape->items_) {
        if (!d->Is(Kind::kInt)) Fail("array shape entries must be ints, got " + d->Describe());
        out.push_back(d->int_);
      }
    } else {
      Fail("array shape must be a tuple of ints, got " + shape->Describe());
    }
    for (int64_t d : out) {
      if (d < 0) Fail("negative array dimension " + std::to_string(d));
    }
    return out;
  }

  // Bytes an array of this shape and dtype needs, with overflow checks.
  uint64_t ArrayBytes(const std::vector<int64_t>& shape, DType dtype) {
    // Overflow is checked over the non-zero dimensions, so numel() never overflows either.
    uint64_t n = DTypeSize(dtype);
    bool zero = false;
    for (int64_t d : shape) {
      if (d == 0) {
        zero = true;
        continue;
      }
      if (static_cast<uint64_t>(d) > (std::numeric_limits<uint64_t>::max() >> 2) / n) {
        Fail("array shape overflows");
      }
      n *= static_cast<uint64_t>(d);
    }
    return zero ? 0 : n;
  }

  void FillArray(NdArray& array, DType dtype, std::vector<int64_t> shape, const Value* raw,
                 bool fortran) {
    const uint64_t need = ArrayBytes(shape, dtype);
    if (!raw->IsStringLike()) {
      Fail("array data must be bytes, got " + raw->Describe() +
           " (object arrays are not supported)");
    }
    // Sizes are checked before anything is copied, so a lying shape never allocates.
    if (raw->Is(Kind::kBytes) && raw->text_.size() != need) {
      Fail("array " + std::string(DTypeName(dtype)) + " declares " + std::to_string(need) +
           " bytes, but its data has " + std::to_string(raw->text_.size()) + " bytes");
    }
    if (raw->Is(Kind::kStr) && raw->text_.size() < need) {
      Fail("array " + std::string(DTypeName(dtype)) + " declares " + std::to_string(need) +
           " bytes, but its data is shorter");
    }
    Charge(need);
    std::string bytes = raw->Is(Kind::kBytes) ? raw->text_ : Latin1Encode(raw);
    if (bytes.size() != need) {
      Fail("array data has " + std::to_string(bytes.size()) + " bytes, expected " +
           std::to_string(need));
    }
    array.dtype = dtype;
    array.shape = std::move(shape);
    if (fortran && array.shape.size() > 1 && need > 0) {
      array.data = FortranToC(bytes, array.shape, DTypeSize(dtype));
    } else {
      array.data = std::move(bytes);
    }
    if (dtype == DType::kBool) {
      for (char& c : array.data) c = c != 0 ? 1 : 0;  // numpy writes 0/1; normalise anyway
    }
  }

  static std::string FortranToC(const std::string& f, const std::vector<int64_t>& shape,
                                size_t item) {
    const size_t ndim = shape.size();
    std::vector<uint64_t> f_stride(ndim);
    uint64_t s = 1;
    for (size_t k = 0; k < ndim; ++k) {
      f_stride[k] = s;
      s *= static_cast<uint64_t>(shape[k]);
    }
    std::string c(f.size(), '\0');
    std::vector<int64_t> idx(ndim, 0);
    const uint64_t numel = s;
    for (uint64_t flat = 0; flat < numel; ++flat) {
      uint64_t off = 0;
      for (size_t k = 0; k < ndim; ++k) off += static_cast<uint64_t>(idx[k]) * f_stride[k];
      std::memcpy(&c[flat * item], &f[off * item], item);
      for (size_t k = ndim; k-- > 0;) {  // C-order odometer
        if (++idx[k] < shape[k]) break;
        idx[k] = 0;
      }
    }
    return c;
  }

  Value* Call(const Value* callable, const Value* args) {
    switch (callable->global_id_) {
      case kReconstruct: {
        const auto& a = TupleArgs(args, 3, 3, "_reconstruct");
        if (!a[0]->Is(Kind::kGlobal) || a[0]->global_id_ != kNdarrayType) {
          Fail("_reconstruct of " + a[0]->Describe() + ": only numpy.ndarray is supported");
        }
        Value* v = New(Kind::kNdarray);
        v->array_ = std::make_unique<NdArray>();
        v->array_pending_ = true;
        return v;
      }
      case kDtypeType: {
        const auto& a = TupleArgs(args, 1, 3, "numpy.dtype");
        if (!a[0]->IsStringLike()) Fail("numpy.dtype of " + a[0]->Describe());
        static const std::pair<const char*, DType> kCodes[] = {
            {"b1", DType::kBool},     {"u1", DType::kUint8},        {"i4", DType::kInt32},
            {"i8", DType::kInt64},    {"f4", DType::kFloat32},      {"f8", DType::kFloat64},
            {"bool", DType::kBool},   {"uint8", DType::kUint8},     {"int32", DType::kInt32},
            {"int64", DType::kInt64}, {"float32", DType::kFloat32}, {"float64", DType::kFloat64}};
        for (const auto& [code, dtype] : kCodes) {
          if (a[0]->text_ == code) {
            Value* v = New(Kind::kDtype);
            v->dtype_ = static_cast<int>(dtype);
            v->text_ = code;
            return v;
          }
        }
        // 'U<n>' / 'S<n>': only for numpy.str_ / numpy.bytes_ scalars (e.g. a shape_id that
        // came out of a numpy array).
        const std::string& code = a[0]->text_;
        int64_t chars = 0;
        if (code.size() >= 2 && (code[0] == 'U' || code[0] == 'S') &&
            ParseInt64(std::string_view(code).substr(1), chars) && chars >= 1 &&
            chars <= (1 << 20)) {
          Value* v = New(Kind::kDtype);
          v->dtype_ = code[0] == 'U' ? kDtypeUnicode : kDtypeByteString;
          v->int_ = chars;
          v->text_ = code;
          return v;
        }
        Fail("numpy dtype '" + Printable(code) +
             "' is not supported (supported: bool, uint8, int32, int64, float32, float64, and "
             "str/bytes scalars)");
      }
      case kFrombuffer: {
        const auto& a = TupleArgs(args, 4, 4, "_frombuffer");
        const DType dtype = ArrayDtype(a[1]);
        if (!a[3]->IsStringLike() || (a[3]->text_ != "C" && a[3]->text_ != "F")) {
          Fail("_frombuffer order must be 'C' or 'F', got " + a[3]->Describe());
        }
        if (!a[0]->Is(Kind::kBytes)) Fail("_frombuffer of " + a[0]->Describe());
        Value* v = New(Kind::kNdarray);
        v->array_ = std::make_unique<NdArray>();
        FillArray(*v->array_, dtype, Shape(a[2]), a[0], a[3]->text_ == "F");
        return v;
      }
      case kScalar: {
        const auto& a = TupleArgs(args, 2, 2, "numpy scalar");
        if (a[0]->Is(Kind::kDtype) &&
            (a[0]->dtype_ == kDtypeUnicode || a[0]->dtype_ == kDtypeByteString)) {
          return StringScalar(a[0], a[1]);
        }
        const DType dtype = ArrayDtype(a[0]);
        Value* v = New(Kind::kNdarray);
        v->array_ = std::make_unique<NdArray>();
        FillArray(*v->array_, dtype, {}, a[1], false);
        return v;
      }
      case kCodecsEncode: {
        const auto& a = TupleArgs(args, 1, 2, "_codecs.encode");
        if (!a[0]->Is(Kind::kStr)) Fail("_codecs.encode of " + a[0]->Describe());
        if (a.size() == 1 ||
            (a[1]->IsStringLike() && (a[1]->text_ == "utf-8" || a[1]->text_ == "utf8"))) {
          return NewText(Kind::kBytes, a[0]->text_);
        }
        if (!IsLatin1Name(a[1])) {
          Fail("_codecs.encode with encoding " + a[1]->Describe() +
               " (only latin1 is used by "
               "pickle)");
        }
        return NewText(Kind::kBytes, Latin1Encode(a[0]));
      }
      case kBytesType:
      case kBytearrayType: {
        const char* name = callable->global_id_ == kBytesType ? "bytes" : "bytearray";
        const auto& a = TupleArgs(args, 0, 2, name);
        if (a.empty()) return NewText(Kind::kBytes, "");
        if (a.size() == 1 && a[0]->Is(Kind::kBytes)) return NewText(Kind::kBytes, a[0]->text_);
        if (a.size() == 2 && a[0]->Is(Kind::kStr) && IsLatin1Name(a[1])) {
          return NewText(Kind::kBytes, Latin1Encode(a[0]));
        }
        Fail(std::string(name) + " of " + a[0]->Describe() + " is not supported");
      }
      case kNdarrayType:
      default:
        Fail("calling " + callable->text_ + " directly is not supported");
    }
  }

  void Build(Value* obj, const Value* state) {
    if (obj->Is(Kind::kDtype)) {
      // (version, byteorder, subarray, names, fields, elsize, alignment, flags[, metadata])
      if (!state->Is(Kind::kTuple) || state->items_.size() < 2) {
        Fail("numpy.dtype state must be a tuple, got " + state->Describe());
      }
      const auto& s = state->items_;
      const Value* order = s[1];
      if (!order->IsStringLike()) Fail("numpy.dtype byte order " + order->Describe());
      if (order->text_ == ">") {
        Fail("big-endian numpy arrays are not supported (dtype '>" + Printable(obj->text_) +
             "'); convert with array.astype(array.dtype.newbyteorder('<'))");
      }
      if (order->text_ != "<" && order->text_ != "|" && order->text_ != "=") {
        Fail("numpy.dtype byte order " + order->Describe());
      }
      for (size_t i = 2; i < std::min<size_t>(s.size(), 5); ++i) {
        if (!s[i]->Is(Kind::kNone)) {
          Fail("structured or sub-array numpy dtypes are not supported");
        }
      }
      return;
    }
    if (obj->Is(Kind::kNdarray) && obj->array_pending_) {
      // (version, shape, dtype, is_fortran, raw) or the version-less 4-tuple of old numpy.
      if (!state->Is(Kind::kTuple) || state->items_.size() < 4 || state->items_.size() > 5) {
        Fail("numpy.ndarray state must be a 4- or 5-tuple, got " + state->Describe());
      }
      const auto& s = state->items_;
      const size_t o = s.size() == 5 ? 1 : 0;
      if (o == 1 && !(s[0]->Is(Kind::kInt) && s[0]->int_ == 1)) {
        Fail("numpy.ndarray state version " + s[0]->Describe() + " (expected 1)");
      }
      if (!s[o + 2]->Is(Kind::kBool) && !s[o + 2]->Is(Kind::kInt)) {
        Fail("numpy.ndarray is_fortran flag " + s[o + 2]->Describe());
      }
      FillArray(*obj->array_, ArrayDtype(s[o + 1]), Shape(s[o]), s[o + 3], s[o + 2]->int_ != 0);
      obj->array_pending_ = false;
      return;
    }
    Fail("BUILD (set object state) on " + obj->Describe() + " is not supported");
  }

  // Python 2 STRING argument: a quoted literal with backslash escapes.
  std::string UnescapeStringLiteral(std::string_view line) {
    if (line.size() < 2 || line.front() != line.back() ||
        (line.front() != '\'' && line.front() != '"')) {
      Fail("STRING argument must be quoted");
    }
    std::string_view s = line.substr(1, line.size() - 2);
    std::string out;
    for (size_t i = 0; i < s.size(); ++i) {
      if (s[i] != '\\' || i + 1 == s.size()) {
        out += s[i];
        continue;
      }
      const char e = s[++i];
      switch (e) {
        case '\\':
          out += '\\';
          break;
        case '\'':
          out += '\'';
          break;
        case '"':
          out += '"';
          break;
        case 'a':
          out += '\a';
          break;
        case 'b':
          out += '\b';
          break;
        case 'f':
          out += '\f';
          break;
        case 'n':
          out += '\n';
          break;
        case 'r':
          out += '\r';
          break;
        case 't':
          out += '\t';
          break;
        case 'v':
          out += '\v';
          break;
        case 'x': {
          if (s.size() < i + 3) Fail("bad \\x escape in STRING");
          const int h = HexDigit(s[i + 1]), l = HexDigit(s[i + 2]);
          if (h < 0 || l < 0) Fail("bad \\x escape in STRING");
          out += static_cast<char>(h * 16 + l);
          i += 2;
          break;
        }
        default:
          if (e >= '0' && e <= '7') {
            int v = e - '0';
            for (int k = 0; k < 2 && i + 1 < s.size() && s[i + 1] >= '0' && s[i + 1] <= '7'; ++k) {
              v = v * 8 + (s[++i] - '0');
            }
            out += static_cast<char>(v & 0xFF);
          } else {
            out += '\\';
            out += e;
          }
      }
    }
    return out;
  }

  // Protocol 0 UNICODE argument: raw-unicode-escape (latin-1 bytes, \uXXXX and \UXXXXXXXX).
  std::string DecodeRawUnicodeEscape(std::string_view s) {
    std::string out;
    for (size_t i = 0; i < s.size(); ++i) {
      const unsigned char c = static_cast<unsigned char>(s[i]);
      if (c == '\\' && i + 1 < s.size() && (s[i + 1] == 'u' || s[i + 1] == 'U')) {
        const size_t n = s[i + 1] == 'u' ? 4 : 8;
        if (s.size() - i - 2 < n) Fail("truncated \\u escape in UNICODE");
        uint32_t cp = 0;
        for (size_t k = 0; k < n; ++k) {
          const int d = HexDigit(s[i + 2 + k]);
          if (d < 0) Fail("bad \\u escape in UNICODE");
          cp = cp * 16 + static_cast<uint32_t>(d);
        }
        if (cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) Fail("bad code point in UNICODE");
        AppendUtf8(cp, out);
        i += 1 + n;
      } else {
        AppendUtf8(c, out);
      }
    }
    return out;
  }

  int64_t DecodeLong(std::string_view b) {
    if (b.empty()) return 0;
    const bool negative = (static_cast<uint8_t>(b.back()) & 0x80) != 0;
    const uint8_t fill = negative ? 0xFF : 0x00;
    if (b.size() > 8) {
      for (size_t i = 8; i < b.size(); ++i) {
        if (static_cast<uint8_t>(b[i]) != fill) Fail("integer does not fit in 64 bits");
      }
      if (((static_cast<uint8_t>(b[7]) & 0x80) != 0) != negative) {
        Fail("integer does not fit in 64 bits");
      }
      b = b.substr(0, 8);
    }
    uint64_t v = negative ? ~0ull : 0ull;
    for (size_t i = b.size(); i-- > 0;) v = (v << 8) | static_cast<uint8_t>(b[i]);
    return static_cast<int64_t>(v);
  }

  uint64_t MemoIndexFromLine() {
    int64_t idx;
    if (!ParseInt64(ReadLine(), idx) || idx < 0) Fail("bad memo index");
    return static_cast<uint64_t>(idx);
  }
  void MemoPut(uint64_t index) { memo_[index] = Top(); }
  void MemoGet(uint64_t index) {
    auto it = memo_.find(index);
    if (it == memo_.end()) Fail("memo entry " + std::to_string(index) + " is not defined");
    Push(it->second);
  }

  void Step() {
    switch (op_) {
      case PROTO: {
        const uint64_t p = ReadUintLE(1);
        if (p > 5) Fail("unsupported pickle protocol " + std::to_string(p) + " (0-5 known)");
        return;
      }
      case FRAME: {
        const uint64_t n = ReadUintLE(8);
        if (n > Remaining()) {
          Fail("frame of " + std::to_string(n) + " bytes but only " + std::to_string(Remaining()) +
               " remain: truncated");
        }
        return;
      }
      case MARK:
        if (marks_.size() >= limits_.max_marks) {
          Fail("more than " + std::to_string(limits_.max_marks) + " open MARKs");
        }
        marks_.push_back(stack_.size());
        return;
      case POP:
        if (stack_.size() > Floor()) {
          stack_.pop_back();
        } else {
          PopMark();
        }
        return;
      case POP_MARK:
        PopMark();
        return;
      case DUP:
        Push(Top());
        return;

      case NONE:
        Push(New(Kind::kNone));
        return;
      case NEWTRUE:
        Push(NewBool(true));
        return;
      case NEWFALSE:
        Push(NewBool(false));
        return;
      case INT: {
        const std::string_view line = ReadLine();
        if (line == "00") return Push(NewBool(false));
        if (line == "01") return Push(NewBool(true));
        int64_t v;
        if (!ParseInt64(line, v)) Fail("bad or out-of-range INT '" + Printable(line) + "'");
        Push(NewInt(v));
        return;
      }
      case LONG: {
        std::string_view line = ReadLine();
        if (!line.empty() && line.back() == 'L') line.remove_suffix(1);
        int64_t v;
        if (!ParseInt64(line, v)) Fail("bad or out-of-range LONG '" + Printable(line) + "'");
        Push(NewInt(v));
        return;
      }
      case BININT:
        Push(NewInt(static_cast<int32_t>(static_cast<uint32_t>(ReadUintLE(4)))));
        return;
      case BININT1:
        Push(NewInt(static_cast<int64_t>(ReadUintLE(1))));
        return;
      case BININT2:
        Push(NewInt(static_cast<int64_t>(ReadUintLE(2))));
        return;
      case LONG1: {
        const uint64_t n = ReadUintLE(1);
        Push(NewInt(DecodeLong(ReadBytes(n, "integer"))));
        return;
      }
      case LONG4: {
        const int32_t n = static_cast<int32_t>(static_cast<uint32_t>(ReadUintLE(4)));
        if (n < 0) Fail("negative length " + std::to_string(n));
        Push(NewInt(DecodeLong(ReadBytes(static_cast<uint64_t>(n), "integer"))));
        return;
      }
      case FLOAT: {
        const std::string_view line = ReadLine();
        double v = 0;
        const auto [ptr, ec] = std::from_chars(line.data(), line.data() + line.size(), v);
        if ((ec != std::errc() && ec != std::errc::result_out_of_range) ||
            ptr != line.data() + line.size() || line.empty()) {
          Fail("bad FLOAT '" + Printable(line) + "'");
        }
        Value* f = New(Kind::kFloat);
        f->float_ = v;
        Push(f);
        return;
      }
      case BINFLOAT: {
        std::string_view b = ReadBytes(8, "float");
        uint64_t bits = 0;
        for (int i = 0; i < 8; ++i) bits = (bits << 8) | static_cast<uint8_t>(b[i]);
        Value* f = New(Kind::kFloat);
        std::memcpy(&f->float_, &bits, 8);
        Push(f);
        return;
      }

      case STRING:
        Push(NewText(Kind::kBytes, UnescapeStringLiteral(ReadLine())));
        return;
      case BINSTRING:
        Push(NewText(Kind::kBytes, std::string(ReadBytes(ReadLength(4)))));
        return;
      case SHORT_BINSTRING:
      case SHORT_BINBYTES:
        Push(NewText(Kind::kBytes, std::string(ReadBytes(ReadUintLE(1)))));
        return;
      case BINBYTES:
        Push(NewText(Kind::kBytes, std::string(ReadBytes(ReadUintLE(4)))));
        return;
      case BINBYTES8:
      case BYTEARRAY8:
        Push(NewText(Kind::kBytes, std::string(ReadBytes(ReadUintLE(8)))));
        return;
      case UNICODE: {
        const std::string text = DecodeRawUnicodeEscape(ReadLine());
        Push(NewStr(text));
        return;
      }
      case SHORT_BINUNICODE:
        Push(NewStr(ReadBytes(ReadUintLE(1), "text")));
        return;
      case BINUNICODE:
        Push(NewStr(ReadBytes(ReadUintLE(4), "text")));
        return;
      case BINUNICODE8:
        Push(NewStr(ReadBytes(ReadUintLE(8), "text")));
        return;

      case EMPTY_LIST:
        Push(New(Kind::kList));
        return;
      case EMPTY_DICT:
        Push(New(Kind::kDict));
        return;
      case EMPTY_TUPLE:
        Push(New(Kind::kTuple));
        return;
      case LIST: {
        const std::vector<Value*> items = PopMark();
        Value* list = New(Kind::kList);
        list->items_.assign(items.begin(), items.end());
        for (const Value* item : items) RaiseDepth(list, item);
        Push(list);
        return;
      }
      case TUPLE:
        Push(MakeTuple(PopMark()));
        return;
      case TUPLE1:
      case TUPLE2:
      case TUPLE3: {
        const size_t n = op_ - TUPLE1 + 1;
        std::vector<Value*> items(n);
        for (size_t i = n; i-- > 0;) items[i] = Pop();
        Push(MakeTuple(items));
        return;
      }
      case DICT: {
        const std::vector<Value*> items = PopMark();
        if (items.size() % 2 != 0) Fail("odd number of items for a dict");
        Value* dict = New(Kind::kDict);
        for (size_t i = 0; i < items.size(); i += 2) SetItem(dict, items[i], items[i + 1]);
        Push(dict);
        return;
      }
      case APPEND: {
        Value* item = Pop();
        Value* list = Top();
        if (!list->Is(Kind::kList)) Fail("APPEND to " + list->Describe());
        list->items_.push_back(item);
        RaiseDepth(list, item);
        return;
      }
      case APPENDS: {
        const std::vector<Value*> items = PopMark();
        Value* list = Top();
        if (!list->Is(Kind::kList)) Fail("APPENDS to " + list->Describe());
        for (Value* item : items) {
          list->items_.push_back(item);
          RaiseDepth(list, item);
        }
        return;
      }
      case SETITEM: {
        Value* value = Pop();
        Value* key = Pop();
        Value* dict = Top();
        if (!dict->Is(Kind::kDict)) Fail("SETITEM on " + dict->Describe());
        SetItem(dict, key, value);
        return;
      }
      case SETITEMS: {
        const std::vector<Value*> items = PopMark();
        Value* dict = Top();
        if (!dict->Is(Kind::kDict)) Fail("SETITEMS on " + dict->Describe());
        if (items.size() % 2 != 0) Fail("odd number of items for SETITEMS");
        for (size_t i = 0; i < items.size(); i += 2) SetItem(dict, items[i], items[i + 1]);
        return;
      }

      case PUT:
        MemoPut(MemoIndexFromLine());
        return;
      case BINPUT:
        MemoPut(ReadUintLE(1));
        return;
      case LONG_BINPUT:
        MemoPut(ReadUintLE(4));
        return;
      case MEMOIZE:
        MemoPut(memo_.size());
        return;
      case GET:
        MemoGet(MemoIndexFromLine());
        return;
      case BINGET:
        MemoGet(ReadUintLE(1));
        return;
      case LONG_BINGET:
        MemoGet(ReadUintLE(4));
        return;

      case GLOBAL: {
        const std::string_view module = ReadLine();
        const std::string_view name = ReadLine();
        Push(MakeGlobal(module, name));
        return;
      }
      case STACK_GLOBAL: {
        Value* name = Pop();
        Value* module = Pop();
        if (!module->Is(Kind::kStr) || !name->Is(Kind::kStr)) {
          Fail("STACK_GLOBAL needs two str, got " + module->Describe() + " and " +
               name->Describe());
        }
        Push(MakeGlobal(module->text_, name->text_));
        return;
      }
      case INST: {
        const std::string_view module = ReadLine();
        const std::string_view name = ReadLine();
        MakeGlobal(module, name);  // refuses anything not allowed, naming it
        Fail("INST (create an instance) is not supported");
      }
      case REDUCE: {
        Value* args = Pop();
        Value* callable = Pop();
        if (!callable->Is(Kind::kGlobal)) {
          Fail("REDUCE calls " + callable->Describe() + "; only the numpy globals are known");
        }
        Push(Call(callable, args));
        return;
      }
      case BUILD: {
        Value* state = Pop();
        Build(Top(), state);
        return;
      }
      case READONLY_BUFFER:
        if (!Top()->Is(Kind::kBytes)) Fail("READONLY_BUFFER on " + Top()->Describe());
        return;

      case OBJ:
      case NEWOBJ:
      case NEWOBJ_EX:
        Fail(
            "object construction is not supported: this reader only builds plain data and "
            "numpy arrays");
      case PERSID:
      case BINPERSID:
        Fail("persistent references (external objects) are not supported");
      case EXT1:
      case EXT2:
      case EXT4:
        Fail("copyreg extension references (hidden globals) are not supported");
      case NEXT_BUFFER:
        Fail("out-of-band buffers are not supported: re-pickle with in-band data");
      case EMPTY_SET:
      case ADDITEMS:
      case FROZENSET:
        Fail("sets are not supported");
      default: {
        static const char* kHex = "0123456789abcdef";
        std::string hex = "0x";
        hex += kHex[op_ >> 4];
        hex += kHex[op_ & 15];
        Fail("unknown opcode " + hex + ": not a pickle, or corrupt");
      }
    }
  }

  // Rejects cycles (a list that contains itself) and computes exact nesting depths, without
  // recursion, so that consumers can recurse over the tree safely.
  void CheckTree(Value* root) {
    struct Frame {
      Value* value;
      size_t next;
    };
    auto child_count = [](const Value* v) {
      return v->Is(Kind::kDict) ? 2 * v->dict_items_.size() : v->items_.size();
    };
    auto child = [](const Value* v, size_t i) -> Value* {
      const Value* c = v->Is(Kind::kDict) ? (i % 2 == 0 ? v->dict_items_[i / 2].first
                                                        : v->dict_items_[i / 2].second)
                                          : v->items_[i];
      return const_cast<Value*>(c);  // every value is owned, mutable, by this document
    };
    // An array made by _reconstruct whose BUILD never came has no data: refuse it.
    auto check_leaf = [this](const Value* v) {
      if (v->kind_ == Kind::kNdarray && v->array_pending_) {
        op_offset_ = data_.size() - 1;
        op_ = STOP;
        Fail("numpy array without its state (the BUILD after _reconstruct is missing)");
      }
    };
    check_leaf(root);
    if (!IsContainer(root->kind_)) return;
    std::vector<Frame> path;
    root->visit_ = 1;
    root->depth_ = 1;
    path.push_back({root, 0});
    while (!path.empty()) {
      Frame& top = path.back();
      if (top.next == child_count(top.value)) {
        top.value->visit_ = 2;
        const uint32_t d = top.value->depth_;
        path.pop_back();
        if (!path.empty() && d + 1 > path.back().value->depth_) {
          path.back().value->depth_ = d + 1;
        }
        continue;
      }
      Value* c = child(top.value, top.next++);
      check_leaf(c);
      if (!IsContainer(c->kind_)) continue;
      if (c->visit_ == 1) {
        op_offset_ = data_.size() - 1;
        op_ = STOP;
        Fail("a container contains itself (cyclic data is not supported)");
      }
      if (c->visit_ == 2) {
        if (c->depth_ + 1 > top.value->depth_) top.value->depth_ = c->depth_ + 1;
      } else {
        if (path.size() >= limits_.max_depth) {
          op_offset_ = data_.size() - 1;
          op_ = STOP;
          Fail("containers nested deeper than " + std::to_string(limits_.max_depth) + " levels");
        }
        c->visit_ = 1;
        c->depth_ = 1;
        path.push_back({c, 0});
      }
    }
  }

  std::string_view data_;
  size_t pos_ = 0;
  size_t op_offset_ = 0;
  uint8_t op_ = 0;
  const std::string& source_;
  Limits limits_;
  uint64_t budget_ = 0;
  uint64_t materialised_ = 0;
  Document doc_;
  std::vector<Value*> stack_;
  std::vector<size_t> marks_;
  std::unordered_map<uint64_t, Value*> memo_;
  std::unordered_map<const Value*, std::unordered_map<std::string, size_t>> dict_index_;
  std::unordered_map<const Value*, std::string> tuple_key_;  // tuple -> its interned id
  std::unordered_map<std::string, size_t> tuple_ids_;        // tuple contents -> id
};

Document Parse(std::string_view bytes, const std::string& source, const Limits& limits) {
  return Parser(bytes, source, limits).Run();
}

Document ParseFile(const std::string& path, const Limits& limits) {
  struct stat st {};
  if (stat(path.c_str(), &st) != 0) {
    throw InputError(path, "", std::string("cannot open: ") + std::strerror(errno));
  }
  if (S_ISDIR(st.st_mode)) throw InputError(path, "", "is a folder; expected a pickle file");
  if (static_cast<uint64_t>(st.st_size) > limits.max_file_bytes) {
    throw InputError(path, "",
                     "file of " + std::to_string(st.st_size) +
                         " bytes is larger than the limit of " +
                         std::to_string(limits.max_file_bytes));
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "", std::string("cannot open: ") + std::strerror(errno));
  std::string data(static_cast<size_t>(st.st_size), '\0');
  in.read(data.data(), static_cast<std::streamsize>(data.size()));
  if (static_cast<size_t>(in.gcount()) != data.size()) {
    throw InputError(path, "", "read error (file changed while reading?)");
  }
  if (data.empty()) throw InputError(path, "", "empty file; expected a pickle");
  return Parse(data, path, limits);
}

}  // namespace affordbench::pickle
