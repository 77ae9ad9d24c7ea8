// The protocol block (shake-v2, or the superseded shake-v1): YAML parsing with strict keys,
// types and ranges.
#include <yaml-cpp/yaml.h>

#include <charconv>
#include <cmath>
#include <limits>
#include <sstream>

#include "affordbench/core/error.h"
#include "affordbench/core/files.h"
#include "affordbench/sim/trial.h"

namespace affordbench {
namespace {

enum class Range { kPositive, kNonNegative, kAny };

struct DoubleField {
  const char* key;
  double ProtocolParams::*member;
  Range range;
};
struct IntField {
  const char* key;
  int ProtocolParams::*member;
  int min_value;
};

const DoubleField kDoubleFields[] = {
    {"time_step_s", &ProtocolParams::time_step_s, Range::kPositive},
    {"gravity_m_s2", &ProtocolParams::gravity_m_s2, Range::kNonNegative},
    {"friction", &ProtocolParams::friction, Range::kNonNegative},
    {"spawn_penetration_tolerance_m", &ProtocolParams::spawn_penetration_tolerance_m,
     Range::kNonNegative},
    {"close_speed_m_s", &ProtocolParams::close_speed_m_s, Range::kPositive},
    {"close_force_n", &ProtocolParams::close_force_n, Range::kPositive},
    {"close_timeout_s", &ProtocolParams::close_timeout_s, Range::kPositive},
    {"stall_speed_m_s", &ProtocolParams::stall_speed_m_s, Range::kPositive},
    {"stall_time_s", &ProtocolParams::stall_time_s, Range::kNonNegative},
    {"squeeze_ramp_s", &ProtocolParams::squeeze_ramp_s, Range::kNonNegative},
    {"settle_s", &ProtocolParams::settle_s, Range::kNonNegative},
    {"lift_height_m", &ProtocolParams::lift_height_m, Range::kNonNegative},
    {"lift_duration_s", &ProtocolParams::lift_duration_s, Range::kNonNegative},
    {"shake_translation_m", &ProtocolParams::shake_translation_m, Range::kNonNegative},
    {"shake_rotation_rad", &ProtocolParams::shake_rotation_rad, Range::kNonNegative},
    {"shake_frequency_hz", &ProtocolParams::shake_frequency_hz, Range::kPositive},
    {"hold_s", &ProtocolParams::hold_s, Range::kNonNegative},
    {"success_max_translation_m", &ProtocolParams::success_max_translation_m, Range::kPositive},
    {"success_max_rotation_rad", &ProtocolParams::success_max_rotation_rad, Range::kPositive},
    {"unstable_speed_m_s", &ProtocolParams::unstable_speed_m_s, Range::kPositive},
    {"contact_stiffness_n_m", &ProtocolParams::contact_stiffness_n_m, Range::kPositive},
    {"contact_regularization", &ProtocolParams::contact_regularization, Range::kPositive},
    {"contact_damping_ratio", &ProtocolParams::contact_damping_ratio, Range::kNonNegative},
    {"torsional_friction_m", &ProtocolParams::torsional_friction_m, Range::kNonNegative},
};
const IntField kIntFields[] = {
    {"solver_iterations", &ProtocolParams::solver_iterations, 1},
    {"shake_cycles", &ProtocolParams::shake_cycles, 0},
};

struct FunctionDoubleField {
  const char* key;
  double FunctionProtocol::*member;
  Range range;
};
const FunctionDoubleField kFunctionDoubleFields[] = {
    {"opening_clearance_m", &FunctionProtocol::opening_clearance_m, Range::kNonNegative},
    {"blade_clearance_m", &FunctionProtocol::blade_clearance_m, Range::kNonNegative},
    {"pour_tilt_rad", &FunctionProtocol::pour_tilt_rad, Range::kNonNegative},
    {"pour_tilt_s", &FunctionProtocol::pour_tilt_s, Range::kPositive},
    {"pour_hold_s", &FunctionProtocol::pour_hold_s, Range::kNonNegative},
    {"contain_acceleration_m_s2", &FunctionProtocol::contain_acceleration_m_s2,
     Range::kNonNegative},
    {"contain_frequency_hz", &FunctionProtocol::contain_frequency_hz, Range::kPositive},
    {"task_force_n", &FunctionProtocol::task_force_n, Range::kNonNegative},
    {"task_force_s", &FunctionProtocol::task_force_s, Range::kPositive},
    {"pound_force_n", &FunctionProtocol::pound_force_n, Range::kNonNegative},
    {"pound_duration_s", &FunctionProtocol::pound_duration_s, Range::kPositive},
    {"settle_after_s", &FunctionProtocol::settle_after_s, Range::kNonNegative},
};

std::string Describe(const YAML::Node& node) {
  if (node.IsScalar()) return "'" + node.Scalar() + "'";
  if (node.IsSequence()) return "a list";
  if (node.IsMap()) return "a mapping";
  return "nothing";
}

double ReadDouble(const YAML::Node& node, const std::string& source, const std::string& path,
                  Range range) {
  double value = std::numeric_limits<double>::quiet_NaN();
  if (node.IsScalar()) {
    try {
      value = node.as<double>();
    } catch (const YAML::Exception&) {
    }
  }
  if (!std::isfinite(value)) {
    throw InputError(source, path, "expected a finite number, got " + Describe(node));
  }
  if (range == Range::kPositive && !(value > 0.0)) {
    throw InputError(source, path, "expected a number > 0, got " + node.Scalar());
  }
  if (range == Range::kNonNegative && !(value >= 0.0)) {
    throw InputError(source, path, "expected a number >= 0, got " + node.Scalar());
  }
  return value;
}

int ReadInt(const YAML::Node& node, const std::string& source, const std::string& path,
            int min_value) {
  int value = 0;
  bool ok = node.IsScalar();
  if (ok) {
    try {
      value = node.as<int>();
    } catch (const YAML::Exception&) {
      ok = false;
    }
  }
  if (!ok) throw InputError(source, path, "expected an integer, got " + Describe(node));
  if (value < min_value) {
    throw InputError(
        source, path,
        "expected an integer >= " + std::to_string(min_value) + ", got " + std::to_string(value));
  }
  return value;
}

FunctionProtocol ParseFunctionProtocol(const YAML::Node& node, const std::string& source,
                                       const std::string& prefix) {
  FunctionProtocol function;
  if (!node.IsMap()) {
    throw InputError(source, prefix,
                     "expected a mapping of functional-test parameters (e.g. {enabled: true})");
  }
  for (const auto& entry : node) {
    const std::string key = entry.first.IsScalar() ? entry.first.Scalar() : "?";
    const std::string path = prefix + "." + key;
    const YAML::Node& value = entry.second;
    bool known = false;
    if (key == "name") {
      if (!value.IsScalar() || value.Scalar() != "function-v1") {
        throw InputError(source, path,
                         "unknown functional test " + Describe(value) + "; expected 'function-v1'");
      }
      known = true;
    } else if (key == "enabled") {
      bool enabled = false;
      if (!value.IsScalar() || !YAML::convert<bool>::decode(value, enabled)) {
        throw InputError(source, path, "expected true or false, got " + Describe(value));
      }
      function.enabled = enabled;
      known = true;
    } else if (key == "contain_cycles") {
      function.contain_cycles = ReadInt(value, source, path, 0);
      known = true;
    }
    for (const FunctionDoubleField& f : kFunctionDoubleFields) {
      if (key == f.key) {
        function.*(f.member) = ReadDouble(value, source, path, f.range);
        known = true;
      }
    }
    if (!known) {
      std::string keys = "name, enabled, contain_cycles";
      for (const FunctionDoubleField& f : kFunctionDoubleFields) keys += std::string(", ") + f.key;
      throw InputError(source, path, "unknown functional-test key; known keys: " + keys);
    }
  }
  return function;
}

std::string ShortestText(double value) {
  // Shortest text that reads back to the same double (0.1, not 0.10000000000000001).
  char number[32];
  const auto end = std::to_chars(number, number + sizeof(number), value).ptr;
  return std::string(number, end);
}

}  // namespace

const char* OutcomeName(Outcome outcome) {
  switch (outcome) {
    case Outcome::kSuccess:
      return "success";
    case Outcome::kSlipped:
      return "slipped";
    case Outcome::kEmpty:
      return "empty";
    case Outcome::kCollisionAtSpawn:
      return "collision_at_spawn";
    case Outcome::kUnstable:
      return "unstable";
  }
  return "unknown";
}

ProtocolParams ProtocolParams::ShakeV1() {
  ProtocolParams p;
  p.name = "shake-v1";
  p.time_step_s = 1.0 / 240.0;
  p.solver_iterations = 50;
  p.shake_rotation_rad = 0.2;
  return p;
}

ProtocolParams ParseProtocol(const YAML::Node& node, const std::string& source,
                             const std::string& key_prefix) {
  ProtocolParams params;
  const std::string prefix = key_prefix.empty() ? "" : key_prefix + ".";
  if (!node || node.IsNull()) return params;
  if (!node.IsMap()) {
    throw InputError(source, key_prefix, "expected a mapping of protocol parameters");
  }
  // The name picks the defaults the other keys override, wherever it stands in the mapping.
  if (const YAML::Node name = node["name"]) {
    if (!name.IsScalar() || (name.Scalar() != "shake-v1" && name.Scalar() != "shake-v2")) {
      throw InputError(source, prefix + "name",
                       "unknown protocol " + Describe(name) +
                           "; expected 'shake-v2' (or the "
                           "superseded 'shake-v1')");
    }
    if (name.Scalar() == "shake-v1") params = ProtocolParams::ShakeV1();
  }
  for (const auto& entry : node) {
    const std::string key = entry.first.IsScalar() ? entry.first.Scalar() : "?";
    const std::string path = prefix + key;
    const YAML::Node& value = entry.second;
    bool known = false;
    if (key == "name") known = true;  // handled above
    if (key == "function") {
      params.function = ParseFunctionProtocol(value, source, path);
      known = true;
    }
    if (key == "physics_version") {
      // Written by ProtocolToYaml into records; a protocol from another physics version would
      // not give the verdicts it was recorded with.
      known = true;
      const int version = ReadInt(value, source, path, 1);
      if (version != kPhysicsVersion) {
        throw InputError(source, path,
                         "recorded with physics version " + std::to_string(version) +
                             "; this build simulates version " + std::to_string(kPhysicsVersion) +
                             " (remove the key to run these parameters on it)");
      }
    }
    for (const DoubleField& f : kDoubleFields) {
      if (key == f.key) {
        params.*(f.member) = ReadDouble(value, source, path, f.range);
        known = true;
      }
    }
    for (const IntField& f : kIntFields) {
      if (key == f.key) {
        params.*(f.member) = ReadInt(value, source, path, f.min_value);
        known = true;
      }
    }
    if (!known) {
      std::string keys = "name, physics_version, function";
      for (const DoubleField& f : kDoubleFields) keys += std::string(", ") + f.key;
      for (const IntField& f : kIntFields) keys += std::string(", ") + f.key;
      throw InputError(source, path, "unknown protocol key; known keys: " + keys);
    }
  }
  if (params.time_step_s > 0.05) {
    throw InputError(source, prefix + "time_step_s", "expected at most 0.05 s");
  }
  return params;
}

ProtocolParams LoadProtocolFile(const std::string& path) {
  const std::string text = ReadFileOrThrow(path);
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::ParserException& e) {
    throw InputError(path, "line " + std::to_string(e.mark.line + 1), "malformed YAML: " + e.msg);
  }
  if (root.IsMap() && root.size() == 1 && root["protocol"]) {
    return ParseProtocol(root["protocol"], path, "protocol");
  }
  return ParseProtocol(root, path, "");
}

std::string ProtocolToYaml(const ProtocolParams& protocol) {
  std::ostringstream out;
  out << "name: " << protocol.name << "\n";
  out << "physics_version: " << kPhysicsVersion << "\n";
  for (const DoubleField& f : kDoubleFields) {
    out << f.key << ": " << ShortestText(protocol.*(f.member)) << "\n";
  }
  for (const IntField& f : kIntFields) out << f.key << ": " << protocol.*(f.member) << "\n";
  // Only an enabled functional test is written: a run without one keeps the protocol text
  // (and so the scenario hash) it had before function-v1 existed.
  if (protocol.function.enabled) {
    const FunctionProtocol& f = protocol.function;
    out << "function:\n  name: " << f.name << "\n  enabled: true\n";
    for (const FunctionDoubleField& field : kFunctionDoubleFields) {
      out << "  " << field.key << ": " << ShortestText(f.*(field.member)) << "\n";
    }
    out << "  contain_cycles: " << f.contain_cycles << "\n";
  }
  return out.str();
}

}  // namespace affordbench
