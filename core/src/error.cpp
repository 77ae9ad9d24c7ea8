#include "affordbench/core/error.h"

namespace affordbench {
namespace {
std::string Compose(const std::string& file, const std::string& field, const std::string& problem) {
  std::string message = file;
  if (!field.empty()) message += (message.empty() ? "" : ": ") + field;
  if (!message.empty()) message += ": ";
  return message + problem;
}
}  // namespace

InputError::InputError(const std::string& file, const std::string& field,
                       const std::string& problem)
    : std::runtime_error(Compose(file, field, problem)), file_(file), field_(field) {}

InputError::InputError(const std::string& message) : std::runtime_error(message) {}

}  // namespace affordbench
