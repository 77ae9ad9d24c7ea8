// File helpers that keep the "no partial output" promise: outputs are written to a temporary
// file beside the target and renamed into place only when complete.
#pragma once

#include <string>

namespace affordbench {

// Reads a whole file; throws InputError(path, "", "cannot read ...") if it cannot.
std::string ReadFileOrThrow(const std::string& path);

// Writes `content` to `path` atomically (temp file + fsync + rename). Throws InputError naming
// the path if the folder is missing or read-only, or the disk is full; leaves no temp file.
void WriteFileAtomic(const std::string& path, const std::string& content);

// Root of the shipped data (the folder holding assets/ and scenarios/): $AFFORDBENCH_HOME if
// set, else the source tree the binary was built from, else two folders above the executable.
std::string DataRoot();

// DataRoot() + "/" + relative.
std::string DataPath(const std::string& relative);

}  // namespace affordbench
