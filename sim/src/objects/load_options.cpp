// Parsing of the loader's user-facing options (scale by unit name).
#include <cmath>
#include <cstdlib>

#include "affordbench/core/error.h"
#include "affordbench/sim/object.h"

namespace affordbench {

double ParseScale(const std::string& text, const std::string& where) {
  if (text == "m") return 1.0;
  if (text == "cm") return 0.01;
  if (text == "mm") return 0.001;
  if (text == "in") return 0.0254;
  char* end = nullptr;
  const double value = text.empty() ? 0.0 : std::strtod(text.c_str(), &end);
  if (text.empty() || end == nullptr || *end != '\0' || !std::isfinite(value) || !(value > 0.0)) {
    throw InputError(where, "scale",
                     "expected m, cm, mm, in or a positive number, got '" + text + "'");
  }
  return value;
}

}  // namespace affordbench
