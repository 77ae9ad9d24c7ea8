// Errors that the CLI turns into one clear message and exit code 2.
#pragma once

#include <stdexcept>
#include <string>

namespace affordbench {

// Bad input from a user-supplied file or argument. `where` names the file (and, where known,
// the line or field); `what` says what was wrong and what was expected.
// Example: InputError("scene.yaml", "protocol.close.speed", "expected a positive number, got -1").
class InputError : public std::runtime_error {
 public:
  InputError(const std::string& file, const std::string& field, const std::string& problem);
  explicit InputError(const std::string& message);

  const std::string& file() const { return file_; }
  const std::string& field() const { return field_; }

 private:
  std::string file_;
  std::string field_;
};

// The CLI's exit codes.
inline constexpr int kExitOk = 0;
inline constexpr int kExitRegression = 1;
inline constexpr int kExitBadInput = 2;

}  // namespace affordbench
