// The .abck checkpoint file (layout in engine/README.md):
//   "ABCKPT\r\n" | u32 version | u32 reserved | u64 header_len | header JSON |
//   u64 payload_len | payload (float32 LE tensors, header order) | u32 CRC32 of all before it
#include <cstring>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "affordbench/core/error.h"
#include "affordbench/core/files.h"
#include "network.h"

namespace affordbench::engine {
namespace {

constexpr char kMagic[8] = {'A', 'B', 'C', 'K', 'P', 'T', '\r', '\n'};
constexpr uint32_t kVersion = 1;

uint32_t Crc32(const char* data, size_t size) {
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

nlohmann::json SaToJson(const SetAbstractionConfig& c) {
  return {{"npoint", c.npoint}, {"radii", c.radii}, {"nsamples", c.nsamples}, {"mlps", c.mlps}};
}

SetAbstractionConfig SaFromJson(const nlohmann::json& j) {
  SetAbstractionConfig c;
  c.npoint = j.at("npoint").get<int>();
  c.radii = j.at("radii").get<std::vector<float>>();
  c.nsamples = j.at("nsamples").get<std::vector<int>>();
  c.mlps = j.at("mlps").get<std::vector<std::vector<int>>>();
  if (c.radii.size() != c.nsamples.size() || c.radii.size() != c.mlps.size() || c.radii.empty())
    throw std::runtime_error("radii, nsamples and mlps must have the same non-zero length");
  for (const auto& m : c.mlps)
    if (m.empty()) throw std::runtime_error("empty MLP");
  return c;
}

}  // namespace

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
                      {"cloud_net0", c.cloud_net0},
                      {"text_net0", c.text_net0},
                      {"diffusion_steps", c.diffusion_steps},
                      {"beta_start", c.beta_start},
                      {"beta_end", c.beta_end},
                      {"p_uncond", c.p_uncond},
                      {"guidance", c.guidance},
                      {"eta_init", c.eta_init}};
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
    c.sa3_mlp = j.at("sa3_mlp").get<std::vector<int>>();
    c.fp3_mlp = j.at("fp3_mlp").get<std::vector<int>>();
    c.fp2_mlp = j.at("fp2_mlp").get<std::vector<int>>();
    c.fp1_mlp = j.at("fp1_mlp").get<std::vector<int>>();
    c.point_feature_dim = j.at("point_feature_dim").get<int>();
    c.text_dim = j.at("text_dim").get<int>();
    c.cloud_net0 = j.at("cloud_net0").get<std::vector<int>>();
    c.text_net0 = j.at("text_net0").get<std::vector<int>>();
    c.diffusion_steps = j.at("diffusion_steps").get<int>();
    c.beta_start = j.at("beta_start").get<double>();
    c.beta_end = j.at("beta_end").get<double>();
    c.p_uncond = j.at("p_uncond").get<double>();
    c.guidance = j.at("guidance").get<double>();
    c.eta_init = j.at("eta_init").get<double>();
    if (c.sa3_mlp.empty() || c.fp3_mlp.empty() || c.fp2_mlp.empty() || c.fp1_mlp.empty() ||
        c.length_scale <= 0 || c.point_feature_dim < 1 || c.text_dim < 1)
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
  Put<uint32_t>(out, Crc32(out.data(), out.size()));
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
  if (version != kVersion) {
    throw InputError(path, "version",
                     "checkpoint format version " + std::to_string(version) +
                         "; this build reads version " + std::to_string(kVersion));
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
  if (Crc32(data.data(), data.size() - 4) != stored) {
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
      const std::vector<int64_t> shape = entry.at("shape").get<std::vector<int64_t>>();
      int64_t numel = 1;
      for (int64_t s : shape) {
        if (s < 0 || s > (int64_t(1) << 32)) throw std::runtime_error("bad shape of " + name);
        numel *= s;
      }
      const size_t bytes = static_cast<size_t>(numel) * sizeof(float);
      if (at + bytes > end) throw std::runtime_error("tensor data shorter than the header says");
      torch::Tensor t = torch::empty(shape, torch::kFloat);
      std::memcpy(t.data_ptr<float>(), data.data() + at, bytes);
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
    if (name.rfind("optim/", 0) == 0) continue;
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
