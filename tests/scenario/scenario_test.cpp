#include "affordbench/sim/scenario.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <string>

#include "affordbench/core/error.h"

namespace affordbench {
namespace {

// The message of the InputError thrown by parsing `yaml`, or "" if it parsed.
std::string ErrorOf(const std::string& yaml) {
  try {
    ParseScenario(yaml, "s.yaml", AFFORDBENCH_SOURCE_DIR);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(Scenario, SamplerStepsDefaultPerSamplerAndStayInRange) {
  auto parse = [](const std::string& sampler) {
    return ParseScenario("objects: [{generated: {category: mug}}]\nqueries: [grasp]\nsampler: " +
                             sampler + "\n",
                         "s.yaml", AFFORDBENCH_SOURCE_DIR)
        .sampler;
  };
  EXPECT_EQ(parse("{name: fast}").name, "fast");
  EXPECT_EQ(parse("{name: fast}").steps, kFastSamplerDefaultSteps);
  EXPECT_EQ(kFastSamplerDefaultSteps, 10);
  EXPECT_EQ(parse("{name: fast, steps: 15}").steps, 15);
  EXPECT_EQ(parse("{name: ddim}").steps, 50);
  EXPECT_NE(ErrorOf("objects: [{generated: {category: mug}}]\nqueries: [grasp]\n"
                    "sampler: {name: fast, steps: 0}\n")
                .find("sampler.steps"),
            std::string::npos);
}

TEST(Scenario, SamplerSelectIsOneNameOrAListWithOversampleAndRefineSteps) {
  auto parse = [](const std::string& sampler) {
    return ParseScenario("objects: [{generated: {category: mug}}]\nqueries: [grasp]\nsampler: " +
                             sampler + "\n",
                         "s.yaml", AFFORDBENCH_SOURCE_DIR)
        .sampler;
  };
  const SamplerSpec defaults = parse("{name: fast}");
  EXPECT_EQ(defaults.select, std::vector<std::string>{"raw"});
  EXPECT_EQ(defaults.oversample, 4);
  EXPECT_EQ(defaults.refine_steps, 0);
  EXPECT_EQ(parse("{select: evaluator}").select, std::vector<std::string>{"evaluator"});
  EXPECT_EQ(parse("{select: [raw, evaluator]}").select,
            (std::vector<std::string>{"raw", "evaluator"}));
  EXPECT_EQ(parse("{select: [evaluator, raw]}").select,
            (std::vector<std::string>{"evaluator", "raw"}));
  const SamplerSpec tuned = parse("{select: evaluator, oversample: 8, refine_steps: 3}");
  EXPECT_EQ(tuned.oversample, 8);
  EXPECT_EQ(tuned.refine_steps, 3);
  // The evaluator's pool: 60 % of the steps (rounded up) and unguided unless given.
  EXPECT_EQ(defaults.pool_steps, 6);
  EXPECT_EQ(defaults.pool_guidance, 0.0);
  EXPECT_EQ(parse("{name: ddim}").pool_steps, 30);
  EXPECT_EQ(parse("{name: fast, steps: 20}").pool_steps, 12);
  const SamplerSpec pool = parse("{select: evaluator, pool_steps: 10, pool_guidance: 0.2}");
  EXPECT_EQ(pool.pool_steps, 10);
  EXPECT_EQ(pool.pool_guidance, 0.2);
  const std::string head = "objects: [{generated: {category: mug}}]\nqueries: [grasp]\nsampler: ";
  const std::string unknown = ErrorOf(head + "{select: best}\n");
  EXPECT_NE(unknown.find("s.yaml:3"), std::string::npos) << unknown;
  EXPECT_NE(unknown.find("sampler.select: expected raw, evaluator or a list of them"),
            std::string::npos)
      << unknown;
  EXPECT_NE(unknown.find("got 'best'"), std::string::npos) << unknown;
  EXPECT_NE(ErrorOf(head + "{select: [raw, best]}\n").find("sampler.select[1]: expected raw"),
            std::string::npos);
  EXPECT_NE(ErrorOf(head + "{select: []}\n").find("sampler.select: expected raw"),
            std::string::npos);
  EXPECT_NE(ErrorOf(head + "{select: {a: 1}}\n").find("got a mapping"), std::string::npos);
  EXPECT_NE(ErrorOf(head + "{select: [raw, raw]}\n")
                .find("sampler.select[1]: selection 'raw' is listed twice"),
            std::string::npos);
  EXPECT_NE(ErrorOf(head + "{oversample: 0}\n")
                .find("sampler.oversample: expected an integer in [1, 1000], got 0"),
            std::string::npos);
  EXPECT_NE(ErrorOf(head + "{refine_steps: -1}\n")
                .find("sampler.refine_steps: expected an integer in [0, 1000], got -1"),
            std::string::npos);
  EXPECT_NE(ErrorOf(head + "{pool_steps: 0}\n")
                .find("sampler.pool_steps: expected an integer in [1, 1000], got 0"),
            std::string::npos);
  EXPECT_NE(ErrorOf(head + "{pool_guidance: -1}\n").find("sampler.pool_guidance"),
            std::string::npos);
}

TEST(Scenario, MinimalScenarioGetsDocumentedDefaults) {
  const Scenario s =
      ParseScenario("objects:\n  - generated: {category: mug, count: 2}\nqueries: [grasp]\n",
                    "dir/demo.yaml", AFFORDBENCH_SOURCE_DIR);
  EXPECT_EQ(s.name, "demo");
  EXPECT_EQ(s.out_dir, "runs/demo");
  EXPECT_EQ(s.poses_per_query, 8);
  EXPECT_EQ(s.sampler.name, "fast");
  EXPECT_EQ(s.sampler.steps, 10);
  EXPECT_DOUBLE_EQ(s.sampler.guidance, 0.2);
  ASSERT_EQ(s.objects.size(), 1u);
  EXPECT_EQ(s.objects[0].generated.category, "mug");
  EXPECT_EQ(s.objects[0].generated.count, 2);
  EXPECT_EQ(s.objects[0].generated.shapes, "v1");
  ASSERT_EQ(s.queries.size(), 1u);
  EXPECT_EQ(s.queries[0].ground_truth, "grasp");
  EXPECT_EQ(s.protocol.name, "shake-v2");
}

TEST(Scenario, QueriesMayNameTheirGroundTruth) {
  const Scenario s = ParseScenario(
      "objects: [{generated: {category: mug}}]\n"
      "queries: [pour, {text: hold the handle, ground_truth: grasp}]\n",
      "s.yaml", AFFORDBENCH_SOURCE_DIR);
  ASSERT_EQ(s.queries.size(), 2u);
  EXPECT_EQ(s.queries[1].text, "hold the handle");
  EXPECT_EQ(s.queries[1].ground_truth, "grasp");
}

TEST(Scenario, MeshPathsResolveAgainstTheDataRoot) {
  const Scenario s = ParseScenario(
      "objects: [{mesh: {file: assets/objects/box_40mm.obj, scale: 2}}]\n"
      "queries: [grasp]\n",
      "elsewhere/s.yaml", "/nonexistent");
  EXPECT_EQ(s.objects[0].mesh.id, "box_40mm");
  EXPECT_DOUBLE_EQ(s.objects[0].mesh.scale, 2.0);
  EXPECT_NE(s.objects[0].mesh.file.find("assets/objects/box_40mm.obj"), std::string::npos);
}

TEST(Scenario, MeshUnitsUpAxisMassAndStrict) {
  auto mesh = [](const std::string& keys) {
    return "objects:\n  - mesh: {file: assets/objects/box_40mm.obj" + keys +
           "}\nqueries: [grasp]\n";
  };
  const Scenario defaults = ParseScenario(mesh(""), "s.yaml", AFFORDBENCH_SOURCE_DIR);
  EXPECT_EQ(defaults.objects[0].mesh.scale, 1.0);
  EXPECT_EQ(defaults.objects[0].mesh.up, "z");
  EXPECT_EQ(defaults.objects[0].mesh.mass_kg, 0.0);
  EXPECT_EQ(defaults.objects[0].mesh.density_kg_m3, 0.0);
  EXPECT_FALSE(defaults.strict);
  const Scenario by_unit =
      ParseScenario("strict: true\n" + mesh(", scale: mm, up: y, mass_kg: 0.2"), "s.yaml",
                    AFFORDBENCH_SOURCE_DIR);
  const Scenario by_number =
      ParseScenario(mesh(", scale: 0.001"), "s.yaml", AFFORDBENCH_SOURCE_DIR);
  EXPECT_EQ(by_unit.objects[0].mesh.scale, by_number.objects[0].mesh.scale);  // bit for bit
  EXPECT_EQ(by_unit.objects[0].mesh.up, "y");
  EXPECT_EQ(by_unit.objects[0].mesh.mass_kg, 0.2);
  EXPECT_TRUE(by_unit.strict);
  EXPECT_EQ(
      ParseScenario(mesh(", scale: in"), "s.yaml", AFFORDBENCH_SOURCE_DIR).objects[0].mesh.scale,
      0.0254);
  const std::string feet = ErrorOf(mesh(", scale: ft"));
  EXPECT_NE(feet.find("objects[0].mesh.scale"), std::string::npos) << feet;
  EXPECT_NE(feet.find("m, cm, mm, in"), std::string::npos) << feet;
  const std::string up = ErrorOf(mesh(", up: w"));
  EXPECT_NE(up.find("objects[0].mesh.up"), std::string::npos) << up;
  EXPECT_NE(ErrorOf(mesh(", mass_kg: -1")).find("mass_kg"), std::string::npos);
}

TEST(Scenario, GeneratedShapesIsV1OrV2AndABadValueNamesTheKey) {
  const Scenario s = ParseScenario(
      "objects:\n  - generated: {category: mug, seed: 3}\n"
      "  - generated: {category: bowl, count: 2, seed: 3, shapes: v2}\nqueries: [grasp]\n",
      "s.yaml", AFFORDBENCH_SOURCE_DIR);
  ASSERT_EQ(s.objects.size(), 2u);
  EXPECT_EQ(s.objects[0].generated.shapes, "v1");
  EXPECT_EQ(s.objects[1].generated.shapes, "v2");
  EXPECT_EQ(s.objects[1].generated.count, 2);
  for (const std::string bad : {"v3", "V2", "[v2]"}) {
    const std::string e = ErrorOf("objects:\n  - generated: {category: mug, shapes: " + bad +
                                  "}\nqueries: [grasp]\n");
    EXPECT_NE(e.find("s.yaml:2"), std::string::npos) << e;
    EXPECT_NE(e.find("objects[0].generated.shapes"), std::string::npos) << e;
    EXPECT_NE(e.find("expected v1 or v2"), std::string::npos) << e;
  }
}

TEST(Scenario, UnknownKeyIsNamedWithLineAndPath) {
  const std::string e =
      ErrorOf("objects: [{generated: {category: mug, cuont: 3}}]\nqueries: [grasp]\n");
  EXPECT_NE(e.find("s.yaml:1"), std::string::npos) << e;
  EXPECT_NE(e.find("objects[0].generated.cuont"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown key"), std::string::npos) << e;
}

TEST(Scenario, WrongTypesAndRangesAreRejected) {
  EXPECT_NE(ErrorOf("objects: [{generated: {category: mug, count: many}}]\nqueries: [grasp]\n")
                .find("objects[0].generated.count: expected an integer"),
            std::string::npos);
  EXPECT_NE(
      ErrorOf("objects: [{generated: {category: mug}}]\nqueries: [grasp]\nposes_per_query: 0\n")
          .find("poses_per_query: expected an integer in [1"),
      std::string::npos);
  EXPECT_NE(ErrorOf("objects: [{generated: {category: mug}}]\nqueries: grasp\n")
                .find("queries: expected a non-empty list"),
            std::string::npos);
  EXPECT_NE(
      ErrorOf("objects: [{generated: {category: mug}}]\nqueries: [grasp]\nsampler: {name: euler}\n")
          .find("sampler.name: expected 'ddim', 'ddpm' or 'fast'"),
      std::string::npos);
  EXPECT_NE(ErrorOf("objects: [{generated: {category: mug}}]\nqueries: ['']\n").find("queries[0]"),
            std::string::npos);
}

TEST(Scenario, MissingFilesAndSectionsAreRejected) {
  EXPECT_NE(ErrorOf("objects: [{mesh: {file: no/such/mesh.obj}}]\nqueries: [grasp]\n")
                .find("objects[0].mesh.file: file 'no/such/mesh.obj' not found"),
            std::string::npos);
  EXPECT_NE(ErrorOf("queries: [grasp]\n").find("objects: is required"), std::string::npos);
  EXPECT_NE(
      ErrorOf("objects: [{generated: {category: mug}}]\nmodel: missing.abck\nqueries: [grasp]\n")
          .find("model: file 'missing.abck' not found"),
      std::string::npos);
  EXPECT_NE(ErrorOf("objects: [{generated: {category: mug}, mesh: {file: x}}]\nqueries: [grasp]\n")
                .find("exactly one of"),
            std::string::npos);
}

TEST(Scenario, MalformedYamlNamesTheLine) {
  const std::string e = ErrorOf("objects:\n  - generated: {category: mug\nqueries: [grasp]\n");
  EXPECT_NE(e.find("malformed YAML"), std::string::npos) << e;
  EXPECT_NE(e.find("s.yaml:"), std::string::npos) << e;
}

TEST(Scenario, ProtocolBlockIsValidatedToo) {
  const Scenario s = ParseScenario(
      "objects: [{generated: {category: mug}}]\nqueries: [grasp]\nprotocol: {friction: 0.5}\n",
      "s.yaml", AFFORDBENCH_SOURCE_DIR);
  EXPECT_DOUBLE_EQ(s.protocol.friction, 0.5);
  EXPECT_FALSE(ErrorOf("objects: [{generated: {category: mug}}]\nqueries: [grasp]\n"
                       "protocol: {frcition: 0.5}\n")
                   .empty());
}

}  // namespace
}  // namespace affordbench
