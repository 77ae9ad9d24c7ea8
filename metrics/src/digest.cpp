#include "affordbench/metrics/digest.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <tuple>

#include "affordbench/core/random.h"

namespace affordbench::metrics {

void Digest::Mix(const unsigned char* data, size_t bytes) {
  for (size_t i = 0; i < bytes; ++i) {
    state_ ^= data[i];
    state_ *= 1099511628211ull;
  }
}

Digest& Digest::AddBytes(const void* data, size_t bytes) {
  Add(static_cast<int64_t>(bytes));
  Mix(static_cast<const unsigned char*>(data), bytes);
  return *this;
}

Digest& Digest::Add(std::string_view text) { return AddBytes(text.data(), text.size()); }

Digest& Digest::Add(double value) {
  uint64_t bits = 0;
  std::memcpy(&bits, &value, sizeof(bits));
  unsigned char bytes[8];
  for (int i = 0; i < 8; ++i) bytes[i] = static_cast<unsigned char>(bits >> (8 * i));
  Mix(bytes, 8);
  return *this;
}

Digest& Digest::Add(int64_t value) {
  unsigned char bytes[8];
  for (int i = 0; i < 8; ++i) {
    bytes[i] = static_cast<unsigned char>(static_cast<uint64_t>(value) >> (8 * i));
  }
  Mix(bytes, 8);
  return *this;
}

std::string Digest::Hex() const {
  char text[17];
  std::snprintf(text, sizeof(text), "%016llx", static_cast<unsigned long long>(Mix64(state_)));
  return text;
}

std::string PoseDigest(const Pose7& X_OG) {
  Digest d;
  for (double v : X_OG) d.Add(v);
  return d.Hex();
}

std::string TrialInputDigest(const std::string& object_asset_hash, const std::string& gripper_hash,
                             const std::string& protocol_text, const Pose7& X_OG) {
  Digest d;
  d.Add(object_asset_hash).Add(gripper_hash).Add(protocol_text);
  for (double v : X_OG) d.Add(v);
  return d.Hex();
}

namespace {

void AddContacts(Digest& d, const std::vector<ContactRecord>& contacts) {
  d.Add(static_cast<int64_t>(contacts.size()));
  for (const ContactRecord& c : contacts) {
    d.Add(static_cast<int64_t>(c.pad));
    for (int i = 0; i < 3; ++i) d.Add(c.p_O[i]);
    for (int i = 0; i < 3; ++i) d.Add(c.n_O[i]);
    d.Add(c.impulse);
  }
}

template <typename T>
void AddVector(Digest& d, const std::vector<T>& values) {
  d.AddBytes(values.data(), values.size() * sizeof(T));
}

void AddPoses(Digest& d, const std::vector<Pose7>& poses) {
  d.Add(static_cast<int64_t>(poses.size()));
  for (const Pose7& p : poses) {
    for (double v : p) d.Add(v);
  }
}

}  // namespace

std::string TrialOutputDigest(const TrialRecord& t) {
  Digest d;
  d.Add(t.outcome).Add(t.spawn_penetration_m).Add(t.opening_after_close_m);
  d.Add(t.object_translation_m).Add(t.object_rotation_rad).Add(t.sim_time_s).Add(t.steps);
  AddContacts(d, t.contacts_after_close);
  AddContacts(d, t.contacts_final);
  // The functional verdict only when function-v1 ran: a run without it keeps the digest it had
  // before the test existed (so its baselines stay bit-identical).
  if (t.function_enabled()) {
    d.Add(std::string_view("function-v1")).Add(t.function_test).Add(t.functional_outcome);
    // NaN (not measured) as one canonical value: the store keeps it as NULL.
    d.Add(std::isnan(t.function_clearance_m) ? std::numeric_limits<double>::quiet_NaN()
                                             : t.function_clearance_m);
  }
  return d.Hex();
}

std::string MapDigest(const AffordanceMapRecord& m) {
  Digest d;
  d.Add(std::string_view(AffordanceKindName(m.kind)));
  AddVector(d, m.predicted);
  AddVector(d, m.scores);
  AddVector(d, m.gt_region);
  AddVector(d, m.gt_grasp_region);
  AddPoses(d, m.gt_poses);
  AddPoses(d, m.predicted_poses);
  // A non-raw selection's deterministic outputs; a raw map keeps the digest it had before
  // selections existed.
  if (m.selection != kSelectionRaw) {
    d.Add(std::string_view("select")).Add(m.selection);
    AddVector(d, m.pose_scores);
    AddVector(d, m.pose_collides);
    d.Add(m.candidates).Add(m.collision_dropped);
  }
  return d.Hex();
}

std::string CloudDigest(const ObjectCloudRecord& cloud) {
  Digest d;
  d.Add(static_cast<int64_t>(cloud.points.size()));
  for (const auto& p : cloud.points) {
    for (int i = 0; i < 3; ++i) d.Add(static_cast<double>(p[i]));
  }
  return d.Hex();
}

MapPartDigest MapPartDigestOf(const AffordanceMapRecord& map) {
  return {map.object_id, map.text, map.selection, MapDigest(map)};
}

CloudPartDigest CloudPartDigestOf(const ObjectCloudRecord& cloud) {
  return {cloud.object_id, CloudDigest(cloud)};
}

std::string RunDigest(std::vector<TrialRecord> trials, std::vector<AffordanceMapRecord> maps,
                      std::vector<ObjectCloudRecord> clouds) {
  std::vector<MapPartDigest> map_parts;
  map_parts.reserve(maps.size());
  for (const auto& m : maps) map_parts.push_back(MapPartDigestOf(m));
  std::vector<CloudPartDigest> cloud_parts;
  cloud_parts.reserve(clouds.size());
  for (const auto& c : clouds) cloud_parts.push_back(CloudPartDigestOf(c));
  return RunDigestOfParts(std::move(trials), std::move(map_parts), std::move(cloud_parts));
}

std::string RunDigestOfParts(std::vector<TrialRecord> trials, std::vector<MapPartDigest> maps,
                             std::vector<CloudPartDigest> clouds) {
  std::sort(trials.begin(), trials.end(),
            [](const TrialRecord& a, const TrialRecord& b) { return a.key < b.key; });
  std::sort(maps.begin(), maps.end(), [](const auto& a, const auto& b) {
    return std::tie(a.object_id, a.text, a.selection) < std::tie(b.object_id, b.text, b.selection);
  });
  // The selection enters only for a run that is not raw-only, so a raw-only run keeps the
  // digest it had before selections existed (the committed ci-smoke baseline).
  bool raw_only = true;
  for (const TrialRecord& t : trials) raw_only = raw_only && t.key.selection == kSelectionRaw;
  for (const auto& m : maps) raw_only = raw_only && m.selection == kSelectionRaw;
  std::sort(clouds.begin(), clouds.end(),
            [](const auto& a, const auto& b) { return a.object_id < b.object_id; });
  Digest d;
  d.Add(static_cast<int64_t>(trials.size()));
  for (const TrialRecord& t : trials) {
    d.Add(t.key.object_id).Add(t.key.affordance).Add(static_cast<int64_t>(t.key.pose_index));
    if (!raw_only) d.Add(t.key.selection);
    d.Add(t.input_digest).Add(t.output_digest.empty() ? TrialOutputDigest(t) : t.output_digest);
  }
  d.Add(static_cast<int64_t>(maps.size()));
  for (const auto& m : maps) {
    d.Add(m.object_id).Add(m.text);
    if (!raw_only) d.Add(m.selection);
    d.Add(m.digest);
  }
  d.Add(static_cast<int64_t>(clouds.size()));
  for (const auto& c : clouds) d.Add(c.object_id).Add(c.digest);
  return d.Hex();
}

}  // namespace affordbench::metrics
