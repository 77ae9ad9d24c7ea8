# Regression benchmark run by .ci/run against scenarios/ci-smoke.baseline.json:
# `affordbench bench scenarios/ci-smoke.yaml --baseline scenarios/ci-smoke.baseline.json`.
# Small enough for CI (about a minute), large enough that a change which breaks grasping or the
# engine moves a rate out of its Wilson interval.
name: ci-smoke
seed: 11
objects:
  - generated: {category: mug, count: 3, seed: 201}
  - generated: {category: knife, count: 3, seed: 202}
  - generated: {category: hammer, count: 2, seed: 203}
queries:
  - grasp
  - cut
  - {text: grip, ground_truth: grasp}
poses_per_query: 16
# Both pose selections on the same objects: the paper's raw draws and the grasp evaluator's pick
# of four times as many (engine/README.md, "Grasp evaluator"), each benched against its own rows.
sampler: {name: fast, guidance: 0.2, select: [raw, evaluator], oversample: 4}
