// libFuzzer target for the restricted unpickler (sim/src/dataset/pickle.h). Built by
// scripts/fuzz.sh only (clang, -fsanitize=fuzzer,address,undefined), never by the main CMake build.
//
// Every input must either parse or throw InputError. Anything else is a finding: a sanitizer
// report, another exception type escaping (libFuzzer aborts on it), a hang, or a broken
// invariant of the returned tree (checked below by walking all of it).
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "affordbench/core/error.h"
#include "pickle.h"

namespace {

using affordbench::pickle::Kind;
using affordbench::pickle::Value;

constexpr uint32_t kMaxDepth = 64;  // Limits{}.max_depth

// The parser promises an acyclic tree no deeper than max_depth whose arrays hold exactly
// numel * itemsize bytes; a plain recursive walk therefore has to terminate.
double Walk(const Value& v, uint32_t depth) {
  if (depth > kMaxDepth + 1) std::abort();
  double sum = 0;
  switch (v.kind()) {
    case Kind::kList:
    case Kind::kTuple:
      for (const Value* item : v.items()) sum += Walk(*item, depth + 1);
      break;
    case Kind::kDict:
      for (const auto& [key, value] : v.dict_items()) {
        sum += Walk(*key, depth + 1) + Walk(*value, depth + 1);
        if (key->IsStringLike() && v.Find(key->text()) == nullptr) std::abort();
      }
      break;
    case Kind::kNdarray: {
      const auto& a = v.array();
      if (a.numel() < 0) std::abort();
      if (a.data.size() != static_cast<size_t>(a.numel()) * DTypeSize(a.dtype)) std::abort();
      for (int64_t i = 0; i < a.numel(); ++i) sum += a.At(static_cast<size_t>(i));
      break;
    }
    case Kind::kBool:
    case Kind::kInt:
    case Kind::kFloat:
      sum += v.number();
      break;
    default:
      sum += static_cast<double>(v.text().size());
  }
  (void)v.Describe();
  return sum;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  try {
    const affordbench::pickle::Document doc = affordbench::pickle::Parse(bytes, "fuzz.pkl");
    volatile double sink = Walk(doc.root(), 1);
    (void)sink;
  } catch (const affordbench::InputError&) {
    // the expected way to refuse input
  }
  return 0;
}
