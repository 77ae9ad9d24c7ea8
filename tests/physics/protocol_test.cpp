#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "affordbench/core/error.h"
#include "affordbench/sim/trial.h"

namespace affordbench {
namespace {

std::string WriteTemp(const std::string& name, const std::string& text) {
  const auto dir = std::filesystem::temp_directory_path() / "affordbench_physics_tests";
  std::filesystem::create_directories(dir);
  const std::string path = (dir / name).string();
  std::ofstream(path) << text;
  return path;
}

// Expects an InputError whose message names every string in `parts`.
template <typename F>
void ExpectInputError(F f, std::initializer_list<std::string> parts) {
  try {
    f();
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    for (const std::string& p : parts) {
      EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what() << " lacks " << p;
    }
  }
}

TEST(Protocol, DefaultsAreShakeV2) {
  const ProtocolParams p;
  EXPECT_EQ(p.name, "shake-v2");
  EXPECT_DOUBLE_EQ(p.time_step_s, 0.0008);
  EXPECT_EQ(p.solver_iterations, 40);
  EXPECT_DOUBLE_EQ(p.shake_rotation_rad, 0.5);
  EXPECT_DOUBLE_EQ(p.friction, 1.0);
}

// A block naming the superseded protocol starts from its values, wherever the name stands,
// and the other keys still override them.
TEST(Protocol, ShakeV1IsStillReadableWithItsOwnDefaults) {
  const ProtocolParams p =
      ParseProtocol(YAML::Load("close_force_n: 40\nname: shake-v1\n"), "old.yaml");
  EXPECT_EQ(p.name, "shake-v1");
  EXPECT_DOUBLE_EQ(p.time_step_s, 1.0 / 240.0);
  EXPECT_EQ(p.solver_iterations, 50);
  EXPECT_DOUBLE_EQ(p.shake_rotation_rad, 0.2);
  EXPECT_DOUBLE_EQ(p.close_force_n, 40.0);
}

// Records carry the physics version; a record of another version is refused by name.
TEST(Protocol, RecordsOfAnotherPhysicsVersionAreRefused) {
  const std::string text = ProtocolToYaml(ProtocolParams());
  EXPECT_NE(text.find("physics_version: " + std::to_string(kPhysicsVersion)), std::string::npos);
  EXPECT_EQ(ParseProtocol(YAML::Load(text), "run").name, "shake-v2");
  ExpectInputError([] { ParseProtocol(YAML::Load("physics_version: 1"), "old_run.yaml"); },
                   {"old_run.yaml", "protocol.physics_version", "version 1",
                    "simulates version " + std::to_string(kPhysicsVersion)});
}

TEST(Protocol, MissingKeysKeepDefaultsAndGivenKeysAreRead) {
  const ProtocolParams p = ParseProtocol(YAML::Load("close_force_n: 50\nshake_cycles: 3"), "x");
  EXPECT_DOUBLE_EQ(p.close_force_n, 50.0);
  EXPECT_EQ(p.shake_cycles, 3);
  EXPECT_DOUBLE_EQ(p.close_speed_m_s, ProtocolParams().close_speed_m_s);
}

TEST(Protocol, UnknownKeyNamesFileAndKeyPath) {
  ExpectInputError([] { ParseProtocol(YAML::Load("close_forse_n: 5"), "scene.yaml"); },
                   {"scene.yaml", "protocol.close_forse_n", "unknown"});
}

TEST(Protocol, WrongTypeNamesFileAndKeyPath) {
  ExpectInputError([] { ParseProtocol(YAML::Load("friction: high"), "scene.yaml"); },
                   {"scene.yaml", "protocol.friction", "number"});
  ExpectInputError([] { ParseProtocol(YAML::Load("shake_cycles: 2.5"), "scene.yaml"); },
                   {"protocol.shake_cycles", "integer"});
  ExpectInputError([] { ParseProtocol(YAML::Load("time_step_s: -1"), "scene.yaml"); },
                   {"protocol.time_step_s", "> 0"});
  ExpectInputError([] { ParseProtocol(YAML::Load("name: shake-v9"), "scene.yaml"); },
                   {"protocol.name", "shake-v2"});
}

TEST(Protocol, FileWithProtocolBlockIsRead) {
  const std::string path = WriteTemp("block.yaml", "protocol:\n  close_speed_m_s: 0.05\n");
  EXPECT_DOUBLE_EQ(LoadProtocolFile(path).close_speed_m_s, 0.05);
  const std::string bad = WriteTemp("bad_key.yaml", "protocol:\n  speed: 0.05\n");
  ExpectInputError([&] { LoadProtocolFile(bad); }, {bad, "protocol.speed"});
}

TEST(Protocol, MalformedYamlNamesFileAndLine) {
  const std::string path = WriteTemp("malformed.yaml", "close_force_n: 5\nfriction: [1, 2\n");
  ExpectInputError([&] { LoadProtocolFile(path); }, {path, "line", "malformed YAML"});
}

TEST(Protocol, MissingFileIsAnInputError) {
  EXPECT_THROW(LoadProtocolFile("/nonexistent/protocol.yaml"), InputError);
}

TEST(Protocol, YamlRoundTrip) {
  ProtocolParams p;
  p.close_force_n = 33.0;
  p.shake_cycles = 4;
  const ProtocolParams q = ParseProtocol(YAML::Load(ProtocolToYaml(p)), "roundtrip");
  EXPECT_DOUBLE_EQ(q.close_force_n, 33.0);
  EXPECT_EQ(q.shake_cycles, 4);
  EXPECT_DOUBLE_EQ(q.time_step_s, p.time_step_s);
}

TEST(Protocol, FunctionBlockIsOffByDefaultAndRoundTripsWhenEnabled) {
  EXPECT_FALSE(ProtocolParams().function.enabled);
  // A disabled functional test is not written: old runs keep their protocol text.
  EXPECT_EQ(ProtocolToYaml(ProtocolParams()).find("function"), std::string::npos);
  const ProtocolParams p =
      ParseProtocol(YAML::Load("function: {name: function-v1, enabled: true, task_force_n: 1.5, "
                               "contain_cycles: 3}"),
                    "scene.yaml");
  EXPECT_TRUE(p.function.enabled);
  EXPECT_DOUBLE_EQ(p.function.task_force_n, 1.5);
  EXPECT_EQ(p.function.contain_cycles, 3);
  const ProtocolParams q = ParseProtocol(YAML::Load(ProtocolToYaml(p)), "roundtrip");
  EXPECT_TRUE(q.function.enabled);
  EXPECT_DOUBLE_EQ(q.function.task_force_n, 1.5);
  EXPECT_DOUBLE_EQ(q.function.pour_tilt_rad, p.function.pour_tilt_rad);
  EXPECT_EQ(q.function.contain_cycles, 3);
}

TEST(Protocol, BadFunctionBlockNamesTheKeyPath) {
  ExpectInputError([] { ParseProtocol(YAML::Load("function: {enabled: maybe}"), "s.yaml"); },
                   {"s.yaml", "protocol.function.enabled", "true or false"});
  ExpectInputError([] { ParseProtocol(YAML::Load("function: {tilt: 2}"), "s.yaml"); },
                   {"protocol.function.tilt", "unknown functional-test key"});
  ExpectInputError([] { ParseProtocol(YAML::Load("function: {name: function-v7}"), "s.yaml"); },
                   {"protocol.function.name", "function-v1"});
  ExpectInputError([] { ParseProtocol(YAML::Load("function: {task_force_n: -1}"), "s.yaml"); },
                   {"protocol.function.task_force_n", ">= 0"});
  ExpectInputError([] { ParseProtocol(YAML::Load("function: true"), "s.yaml"); },
                   {"protocol.function", "mapping"});
}

}  // namespace
}  // namespace affordbench
