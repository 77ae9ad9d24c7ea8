// File helpers that keep the "no partial output" promise: outputs are written to a temporary
// file beside the target and renamed into place only when complete.
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace affordbench {

// Reads a whole file; throws InputError(path, "", "cannot read ...") if it cannot.
std::string ReadFileOrThrow(const std::string& path);

// Writes `content` to `path` atomically (temp file + fsync + rename). Throws InputError naming
// the path if the folder is missing or read-only, or the disk is full; leaves no temp file.
void WriteFileAtomic(const std::string& path, const std::string& content);

// Writes several files as a set: every temp file is written and synced first, and only if all
// succeeded are they renamed into place; on any failure every temp file is removed and no
// target is touched (a full disk mid-way leaves no partial set).
void WriteFilesAtomic(const std::vector<std::pair<std::string, std::string>>& path_and_content);

// Creates the folder `path` and any missing parents (nothing to do if it exists). Throws
// InputError(path, field, ...) if `path` or a parent exists and is not a folder, or a folder
// cannot be created (read-only file system, procfs, permissions), naming the reason.
void CreateDirectories(const std::string& path, const std::string& field = "");

// Root of the shipped data (the folder holding assets/ and scenarios/): $AFFORDBENCH_HOME if
// set, else the source tree the binary was built from, else two folders above the executable.
std::string DataRoot();

// DataRoot() + "/" + relative.
std::string DataPath(const std::string& relative);

}  // namespace affordbench
