// Replay digests: fixed-size fingerprints of exactly what a trial was given and what it produced,
// so that two runs can be compared bit for bit (`affordbench bench`, metrics/README.md §"Replay
// digests" lists every field that goes in). Doubles enter as their IEEE-754 bits, so a digest
// changes with the last bit of any value; wall times never enter (they are not deterministic).
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "affordbench/core/pose.h"
#include "affordbench/metrics/records.h"

namespace affordbench::metrics {

// An incremental 64-bit digest (FNV-1a over a canonical byte stream, finalised by SplitMix64).
// Strings are length-prefixed, so ("ab", "c") and ("a", "bc") differ.
class Digest {
 public:
  Digest& Add(std::string_view text);
  Digest& Add(double value);  // the bits, not the printed value
  Digest& Add(int64_t value);
  Digest& AddBytes(const void* data, size_t bytes);
  std::string Hex() const;  // 16 lower-case hex digits

 private:
  void Mix(const unsigned char* data, size_t bytes);
  uint64_t state_ = 1469598103934665603ull;
};

// The digest of a pose's seven doubles [qx,qy,qz,qw,tx,ty,tz] (scalar last).
std::string PoseDigest(const Pose7& X_OG);

// A trial's inputs: the object asset hash, the gripper model hash, the protocol text (its name,
// physics version and every parameter) and the pose bits.
std::string TrialInputDigest(const std::string& object_asset_hash, const std::string& gripper_hash,
                             const std::string& protocol_text, const Pose7& X_OG);

// A trial's deterministic outputs: outcome, spawn_penetration_m, opening_after_close_m,
// object_translation_m, object_rotation_rad, sim_time_s, steps and every contact of both phases
// (pad, p_O, n_O, impulse, in order); when function-v1 was enabled (function_test is not "none")
// also function_test, functional_outcome and function_clearance_m (so a run without it keeps
// its digest). Not wall_time_s.
std::string TrialOutputDigest(const TrialRecord& trial);

// An (object, text) map: kind, predicted mask, scores, ground-truth masks, ground-truth and
// predicted poses.
std::string MapDigest(const AffordanceMapRecord& map);
// An object's cloud: its points' bits.
std::string CloudDigest(const ObjectCloudRecord& cloud);

// A run: every trial (key, input and output digest) in key order, every map and every cloud in
// (object, text) order. Independent of the order the arguments come in.
std::string RunDigest(std::vector<TrialRecord> trials, std::vector<AffordanceMapRecord> maps,
                      std::vector<ObjectCloudRecord> clouds);

// The same digest from each map's and cloud's digest computed beforehand (the streaming merge,
// merge.h, digests them as their objects arrive): RunDigest is this over MapDigest and
// CloudDigest of its records.
struct MapPartDigest {
  std::string object_id, text, selection, digest;
};
struct CloudPartDigest {
  std::string object_id, digest;
};
MapPartDigest MapPartDigestOf(const AffordanceMapRecord& map);
CloudPartDigest CloudPartDigestOf(const ObjectCloudRecord& cloud);
std::string RunDigestOfParts(std::vector<TrialRecord> trials, std::vector<MapPartDigest> maps,
                             std::vector<CloudPartDigest> clouds);

}  // namespace affordbench::metrics
