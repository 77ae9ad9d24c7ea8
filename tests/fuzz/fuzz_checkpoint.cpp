// libFuzzer target for the .abck checkpoint reader (engine/src/network.h ReadCheckpoint, in
// engine/src/checkpoint.cpp). Built by scripts/fuzz.sh only; links LibTorch.
//
// Input layout: the checkpoint file without its trailing CRC32. The target appends the right
// CRC before writing the file, so mutations reach the header JSON and the tensor table
// instead of dying at the checksum (which a fuzzer cannot forge). Inputs whose last 4 bytes
// are "!CRC" skip the fix-up (and drop the marker), so the checksum path stays covered.
// Every input must load or throw InputError; anything else is a finding.
#include <array>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>

#include "affordbench/core/error.h"
#include "fuzz_files.h"
#include "network.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string file(reinterpret_cast<const char*>(data), size);
  if (file.size() >= 4 && file.compare(file.size() - 4, 4, "!CRC") == 0) {
    file.resize(file.size() - 4);
  } else {
    const uint32_t crc = affordbench::engine::CheckpointCrc32(file.data(), file.size());
    char bytes[4];
    std::memcpy(bytes, &crc, 4);  // little-endian, as the writer
    file.append(bytes, 4);
  }
  const std::string path = affordbench_fuzz::WriteScratch("model.abck", file);
  try {
    const affordbench::engine::CheckpointContents c = affordbench::engine::ReadCheckpoint(path);
    for (const auto& [name, t] : c.tensors) {
      if (!t.defined() || t.scalar_type() != torch::kFloat) std::abort();
      volatile float sink = t.numel() > 0 ? t.view({-1})[0].item<float>() : 0.0f;
      (void)sink;
    }
  } catch (const affordbench::InputError&) {
    // the expected way to refuse input
  }
  return 0;
}
