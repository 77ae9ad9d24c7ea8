// The .abck checkpoint file (layout in engine/README.md):
//   "ABCKPT\r\n" | u32 version | u32 reserved | u64 header_len | header JSON |
//   u64 payload_len | payload (float32 LE tensors, header order) | u32 CRC32 of all before it
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "affordbench/core/error.h"
#include "affordbench/core/files.h"
#include "network.h"

namespace affordbench::engine {
namespace {

constexpr char kMagic[8] = {'A', 'B', 'C', 'K', 'P', 'T', '\r', '\n'};
// Version 2 adds the grasp evaluator (config "evaluator", tensors "evaluator.*"); version 1
// files read as models without one.
constexpr uint32_t kVersion = 2;
constexpr uint32_t kOldestVersion = 1;

template <typename T>
void Put(std::string& out, T value) {
  char buf[sizeof(T)];
  std::memcpy(buf, &value, sizeof(T));  // little-endian hosts only (x86-64, aarch64)
  out.append(buf, sizeof(T));
}

template <typename T>
T Get(const std::string& in, size_t at) {
  T value;
  std::memcpy(&value, in.data() + at, sizeof(T));
  return value;
}

std::string ShapeString(const std::vector<int64_t>& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? "," : "") + std::to_string(shape[i]);
  return s + "]";
}

// nlohmann's get<int>() static_casts a float, and a float out of int range (1e300) is UB:
// accept only JSON integers that fit.
int64_t IntFromJson(const nlohmann::json& j, int64_t lo, int64_t hi) {
  if (!j.is_number_integer()) {
    throw std::runtime_error(std::string("expected an integer, got ") + j.type_name());
  }
  if (j.is_number_unsigned() && j.get<uint64_t>() > static_cast<uint64_t>(hi)) {
    throw std::runtime_error("integer out of range: " + j.dump());
  }
  const int64_t v = j.get<int64_t>();
  if (v < lo || v > hi) throw std::runtime_error("integer out of range: " + j.dump());
  return v;
}

int IntFromJson(const nlohmann::json& j) {
  return static_cast<int>(
      IntFromJson(j, std::numeric_limits<int>::min(), std::numeric_limits<int>::max()));
}

std::vector<int> IntsFromJson(const nlohmann::json& j) {
  if (!j.is_array()) {
    throw std::runtime_error(std::string("expected a list of integers, got ") + j.type_name());
  }
  std::vector<int> out;
  for (const nlohmann::json& item : j) out.push_back(IntFromJson(item));
  return out;
}

nlohmann::json SaToJson(const SetAbstractionConfig& c) {
  return {{"npoint", c.npoint}, {"radii", c.radii}, {"nsamples", c.nsamples}, {"mlps", c.mlps}};
}

SetAbstractionConfig SaFromJson(const nlohmann::json& j) {
  SetAbstractionConfig c;
  c.npoint = IntFromJson(j.at("npoint"));
  c.radii = j.at("radii").get<std::vector<float>>();
  c.nsamples = IntsFromJson(j.at("nsamples"));
  if (!j.at("mlps").is_array()) throw std::runtime_error("mlps: expected a list of lists");
  for (const nlohmann::json& m : j.at("mlps")) c.mlps.push_back(IntsFromJson(m));
  if (c.radii.size() != c.nsamples.size() || c.radii.size() != c.mlps.size() || c.radii.empty())
    throw std::runtime_error("radii, nsamples and mlps must have the same non-zero length");
  for (const auto& m : c.mlps)
    if (m.empty()) throw std::runtime_error("empty MLP");
  return c;
}

}  // namespace

uint32_t CheckpointCrc32(const char* data, size_t size) {
  static const auto table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  uint32_t crc = 0xFFFFFFFFu;
  for (size_t i = 0; i < size; ++i) {
    crc = table[(crc ^ static_cast<uint8_t>(data[i])) & 0xFF] ^ (crc >> 8);
  }
  return crc ^ 0xFFFFFFFFu;
}

std::string ConfigToJson(const ModelConfig& c) {
  nlohmann::json j = {{"name", c.name},
                      {"length_scale", c.length_scale},
                      {"sa1", SaToJson(c.sa1)},
                      {"sa2", SaToJson(c.sa2)},
                      {"sa3_mlp", c.sa3_mlp},
                      {"fp3_mlp", c.fp3_mlp},
                      {"fp2_mlp", c.fp2_mlp},
                      {"fp1_mlp", c.fp1_mlp},
                      {"point_feature_dim", c.point_feature_dim},
                      {"text_dim", c.text_dim},
                      {"denoiser_widths", c.denoiser_widths},
                      {"cloud_net0", c.cloud_net0},
                      {"text_net0", c.text_net0},
                      {"diffusion_steps", c.diffusion_steps},
                      {"beta_start", c.beta_start},
                      {"beta_end", c.beta_end},
                      {"p_uncond", c.p_uncond},
                      {"guidance", c.guidance},
                      {"eta_init", c.eta_init}};
  if (c.evaluator.enabled) {
    const EvaluatorConfig& e = c.evaluator;
    j["evaluator"] = {{"feature_dim", e.feature_dim}, {"text_dim", e.text_dim},
                      {"neighbours", e.neighbours},   {"crop_depth_m", e.crop_depth_m},
                      {"point_mlp", e.point_mlp},     {"head_mlp", e.head_mlp}};
  }
  return j.dump();
}

ModelConfig ConfigFromJson(const std::string& text, const std::string& source) {
  try {
    const nlohmann::json j = nlohmann::json::parse(text);
    ModelConfig c;
    c.name = j.at("name").get<std::string>();
    c.length_scale = j.at("length_scale").get<double>();
    c.sa1 = SaFromJson(j.at("sa1"));
    c.sa2 = SaFromJson(j.at("sa2"));
    c.sa3_mlp = IntsFromJson(j.at("sa3_mlp"));
    c.fp3_mlp = IntsFromJson(j.at("fp3_mlp"));
    c.fp2_mlp = IntsFromJson(j.at("fp2_mlp"));
    c.fp1_mlp = IntsFromJson(j.at("fp1_mlp"));
    c.point_feature_dim = IntFromJson(j.at("point_feature_dim"));
    c.text_dim = IntFromJson(j.at("text_dim"));
    // Absent in format-1 checkpoints written before the widths were configurable.
    if (j.contains("denoiser_widths")) {
      c.denoiser_widths = IntsFromJson(j.at("denoiser_widths"));
    }
    c.cloud_net0 = IntsFromJson(j.at("cloud_net0"));
    c.text_net0 = IntsFromJson(j.at("text_net0"));
    c.diffusion_steps = IntFromJson(j.at("diffusion_steps"));
    c.beta_start = j.at("beta_start").get<double>();
    c.beta_end = j.at("beta_end").get<double>();
    c.p_uncond = j.at("p_uncond").get<double>();
    c.guidance = j.at("guidance").get<double>();
    c.eta_init = j.at("eta_init").get<double>();
    // Absent: a model without an evaluator (every format-1 checkpoint).
    c.evaluator.enabled = j.contains("evaluator");
    if (c.evaluator.enabled) {
      const nlohmann::json& e = j.at("evaluator");
      c.evaluator.feature_dim = IntFromJson(e.at("feature_dim"));
      c.evaluator.text_dim = IntFromJson(e.at("text_dim"));
      c.evaluator.neighbours = IntFromJson(e.at("neighbours"));
      c.evaluator.crop_depth_m = e.at("crop_depth_m").get<double>();
      c.evaluator.point_mlp = IntsFromJson(e.at("point_mlp"));
      c.evaluator.head_mlp = IntsFromJson(e.at("head_mlp"));
      const auto& em = c.evaluator;
      if (em.feature_dim < 1 || em.text_dim < 1 || em.neighbours < 1 || em.point_mlp.empty() ||
          em.head_mlp.empty() || !std::isfinite(em.crop_depth_m) ||
          *std::min_element(em.point_mlp.begin(), em.point_mlp.end()) < 1 ||
          *std::min_element(em.head_mlp.begin(), em.head_mlp.end()) < 1)
        throw std::runtime_error("evaluator: empty MLP or non-positive width");
    }
    if (c.sa3_mlp.empty() || c.fp3_mlp.empty() || c.fp2_mlp.empty() || c.fp1_mlp.empty() ||
        c.length_scale <= 0 || c.point_feature_dim < 1 || c.text_dim < 1 ||
        c.denoiser_widths.size() != 3 ||
        *std::min_element(c.denoiser_widths.begin(), c.denoiser_widths.end()) < 1)
      throw std::runtime_error("empty MLP or non-positive width/scale");
    return c;
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(source, "config", std::string("invalid model config: ") + e.what());
  }
}

void WriteCheckpoint(const std::string& path, const CheckpointContents& contents) {
  nlohmann::json header;
  header["config"] = nlohmann::json::parse(ConfigToJson(contents.config));
  header["text_encoder"] = contents.encoder_id;
  header["tensors"] = nlohmann::json::array();
  std::string payload;
  for (const auto& [name, tensor] : contents.tensors) {
    const torch::Tensor t = tensor.detach().to(torch::kFloat).contiguous();
    header["tensors"].push_back({{"name", name}, {"shape", t.sizes().vec()}});
    payload.append(reinterpret_cast<const char*>(t.data_ptr<float>()), t.numel() * sizeof(float));
  }
  header["training_state"] = contents.training_state_json.empty()
                                 ? nlohmann::json(nullptr)
                                 : nlohmann::json::parse(contents.training_state_json);
  const std::string header_text = header.dump();
  std::string out(kMagic, sizeof(kMagic));
  Put<uint32_t>(out, kVersion);
  Put<uint32_t>(out, 0);
  Put<uint64_t>(out, header_text.size());
  out += header_text;
  Put<uint64_t>(out, payload.size());
  out += payload;
  Put<uint32_t>(out, CheckpointCrc32(out.data(), out.size()));
  WriteFileAtomic(path, out);
}

CheckpointContents ReadCheckpoint(const std::string& path) {
  const std::string data = ReadFileOrThrow(path);
  const size_t fixed = sizeof(kMagic) + 4 + 4 + 8;
  if (data.size() < sizeof(kMagic) || std::memcmp(data.data(), kMagic, sizeof(kMagic)) != 0) {
    throw InputError(path, "magic", "not an AffordBench checkpoint (.abck): bad magic bytes");
  }
  if (data.size() < fixed) throw InputError(path, "", "truncated checkpoint (header cut off)");
  const uint32_t version = Get<uint32_t>(data, 8);
  if (version < kOldestVersion || version > kVersion) {
    throw InputError(path, "version",
                     "checkpoint format version " + std::to_string(version) +
                         "; this build reads versions " + std::to_string(kOldestVersion) + " to " +
                         std::to_string(kVersion));
  }
  const uint64_t header_len = Get<uint64_t>(data, 16);
  if (header_len > data.size() || fixed + header_len + 8 > data.size()) {
    throw InputError(path, "", "truncated checkpoint (header cut off)");
  }
  const uint64_t payload_len = Get<uint64_t>(data, fixed + header_len);
  const size_t payload_at = fixed + header_len + 8;
  if (payload_len > data.size() || payload_at + payload_len + 4 != data.size()) {
    throw InputError(path, "",
                     payload_at + payload_len + 4 > data.size()
                         ? "truncated checkpoint (tensor data cut off)"
                         : "checkpoint has trailing bytes after the checksum");
  }
  const uint32_t stored = Get<uint32_t>(data, data.size() - 4);
  if (CheckpointCrc32(data.data(), data.size() - 4) != stored) {
    throw InputError(path, "checksum", "checksum mismatch: the checkpoint is corrupted");
  }
  CheckpointContents contents;
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(data.substr(fixed, header_len));
    contents.encoder_id = header.at("text_encoder").get<std::string>();
  } catch (const std::exception& e) {
    throw InputError(path, "header", std::string("invalid header JSON: ") + e.what());
  }
  if (!header.contains("config")) throw InputError(path, "config", "missing model config");
  contents.config = ConfigFromJson(header["config"].dump(), path);
  if (header.contains("training_state") && !header["training_state"].is_null()) {
    contents.training_state_json = header["training_state"].dump();
  }
  size_t at = payload_at;
  const size_t end = payload_at + payload_len;
  try {
    for (const auto& entry : header.at("tensors")) {
      const std::string name = entry.at("name").get<std::string>();
      const nlohmann::json& shape_json = entry.at("shape");
      if (!shape_json.is_array()) throw std::runtime_error("bad shape of " + name);
      std::vector<int64_t> shape;
      int64_t numel = 1;
      for (const nlohmann::json& dim : shape_json) {
        const int64_t s = IntFromJson(dim, 0, int64_t(1) << 32);
        // [2^32, 2^32, ...] overflows int64: the data can never be there anyway.
        if (__builtin_mul_overflow(numel, s, &numel)) {
          throw std::runtime_error("bad shape of " + name);
        }
        shape.push_back(s);
      }
      if (static_cast<uint64_t>(numel) > (end - at) / sizeof(float)) {
        throw std::runtime_error("tensor data shorter than the header says");
      }
      const size_t bytes = static_cast<size_t>(numel) * sizeof(float);
      torch::Tensor t = torch::empty(shape, torch::kFloat);
      // An empty tensor has no storage: memcpy to its null pointer is UB even for 0 bytes.
      if (bytes > 0) std::memcpy(t.data_ptr<float>(), data.data() + at, bytes);
      at += bytes;
      contents.tensors.emplace_back(name, t);
    }
  } catch (const std::exception& e) {
    throw InputError(path, "tensors", e.what());
  }
  if (at != end) throw InputError(path, "tensors", "tensor data longer than the header says");
  return contents;
}

std::vector<std::pair<std::string, torch::Tensor>> NamedModelTensors(net::NetworkImpl& network) {
  std::vector<std::pair<std::string, torch::Tensor>> out;
  for (const auto& item : network.named_parameters()) out.emplace_back(item.key(), item.value());
  for (const auto& item : network.named_buffers()) out.emplace_back(item.key(), item.value());
  return out;
}

void LoadModelTensors(net::NetworkImpl& network,
                      const std::vector<std::pair<std::string, torch::Tensor>>& tensors,
                      const std::string& path) {
  std::map<std::string, torch::Tensor> by_name;
  for (const auto& [name, t] : tensors) {
    if (name.rfind("optim/", 0) == 0 || name.rfind("optim_pose/", 0) == 0 ||
        name.rfind("optim_evaluator/", 0) == 0)
      continue;
    by_name[name] = t;
  }
  torch::NoGradGuard no_grad;
  size_t used = 0;
  for (auto& [name, target] : NamedModelTensors(network)) {
    auto it = by_name.find(name);
    if (it == by_name.end()) {
      throw InputError(path, "tensors." + name,
                       "missing; the checkpoint does not match its own model config");
    }
    if (it->second.sizes() != target.sizes()) {
      throw InputError(path, "tensors." + name,
                       "has shape " + ShapeString(it->second.sizes().vec()) +
                           " but the model config expects " + ShapeString(target.sizes().vec()));
    }
    target.copy_(it->second);
    ++used;
  }
  if (used != by_name.size()) {
    for (const auto& [name, t] : by_name) {
      bool known = false;
      for (auto& [n2, t2] : NamedModelTensors(network)) known |= (n2 == name);
      if (!known) throw InputError(path, "tensors." + name, "unexpected tensor for this config");
    }
  }
}

}  // namespace affordbench::engine
