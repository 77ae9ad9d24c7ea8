#include "affordbench/core/files.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "affordbench/core/error.h"

#ifndef AFFORDBENCH_SOURCE_DIR
#define AFFORDBENCH_SOURCE_DIR ""
#endif

namespace affordbench {

std::string ReadFileOrThrow(const std::string& path) {
  struct stat st {};
  if (stat(path.c_str(), &st) != 0) {
    throw InputError(path, "", std::string("cannot open: ") + std::strerror(errno));
  }
  if (S_ISDIR(st.st_mode)) throw InputError(path, "", "is a folder; expected a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "", std::string("cannot open: ") + std::strerror(errno));
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) throw InputError(path, "", "read error");
  return buffer.str();
}

namespace {

// Writes `content` to `tmp` and syncs it; on failure removes `tmp` and throws naming `path`.
void WriteSyncedTemp(const std::string& path, const std::string& tmp, const std::string& content) {
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) {
    throw InputError(path, "", std::string("cannot write: ") + std::strerror(errno));
  }
  size_t written = 0;
  while (written < content.size()) {
    const ssize_t n = ::write(fd, content.data() + written, content.size() - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      const int err = errno;
      ::close(fd);
      ::unlink(tmp.c_str());
      throw InputError(path, "", std::string("cannot write: ") + std::strerror(err));
    }
    written += static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    throw InputError(path, "", std::string("cannot write: ") + std::strerror(err));
  }
}

std::string TempPathFor(const std::string& path) {
  return path + ".tmp." + std::to_string(getpid());
}

}  // namespace

void WriteFileAtomic(const std::string& path, const std::string& content) {
  WriteFilesAtomic({{path, content}});
}

void WriteFilesAtomic(const std::vector<std::pair<std::string, std::string>>& path_and_content) {
  std::vector<std::string> temps;
  try {
    for (const auto& [path, content] : path_and_content) {
      const std::string tmp = TempPathFor(path);
      WriteSyncedTemp(path, tmp, content);
      temps.push_back(tmp);
    }
  } catch (...) {
    for (const std::string& tmp : temps) ::unlink(tmp.c_str());
    throw;
  }
  for (size_t i = 0; i < temps.size(); ++i) {
    const std::string& path = path_and_content[i].first;
    if (::rename(temps[i].c_str(), path.c_str()) != 0) {
      const int err = errno;
      for (size_t j = i; j < temps.size(); ++j) ::unlink(temps[j].c_str());
      throw InputError(path, "", std::string("cannot write: ") + std::strerror(err));
    }
  }
}

void CreateDirectories(const std::string& path, const std::string& field) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) return;
  if (std::filesystem::exists(path, ec)) {
    throw InputError(path, field, "exists and is not a folder");
  }
  std::filesystem::create_directories(path, ec);
  if (ec || !std::filesystem::is_directory(path)) {
    throw InputError(path, field,
                     "cannot create the folder: " + (ec ? ec.message() : "not created"));
  }
}

namespace {
bool IsDataRoot(const std::string& dir) {
  struct stat st {};
  return !dir.empty() && stat((dir + "/assets/grippers").c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}
}  // namespace

std::string DataRoot() {
  if (const char* env = std::getenv("AFFORDBENCH_HOME"); env != nullptr && *env != '\0') {
    return env;
  }
  if (IsDataRoot(AFFORDBENCH_SOURCE_DIR)) return AFFORDBENCH_SOURCE_DIR;
  char exe[4096];
  const ssize_t n = readlink("/proc/self/exe", exe, sizeof(exe) - 1);
  if (n > 0) {
    exe[n] = '\0';
    std::string dir(exe);
    for (int up = 0; up < 3; ++up) {
      const size_t slash = dir.find_last_of('/');
      if (slash == std::string::npos) break;
      dir.resize(slash);
      if (IsDataRoot(dir)) return dir;
    }
  }
  return ".";
}

std::string DataPath(const std::string& relative) { return DataRoot() + "/" + relative; }

}  // namespace affordbench
