# The README's main job: a few minutes on 2 cores with the shipped model. Instances are new
# (their seeds differ from the training set's), and two queries are phrasings the model never
# saw in training: "grip" (a held-out synonym of grasp) and "hold the handle".
name: quickstart
seed: 7
objects:
  - generated: {category: mug, count: 3, seed: 101}
  - generated: {category: knife, count: 3, seed: 102}
  - generated: {category: bottle, count: 3, seed: 103}
  - generated: {category: hammer, count: 3, seed: 104}
  - generated: {category: pan, count: 2, seed: 105}
queries:
  - grasp
  - wrap grasp
  - open
  - pour
  - cut
  - pound
  - {text: grip, ground_truth: grasp}
  - {text: hold the handle, ground_truth: grasp}
poses_per_query: 16
# Ground-truth poses for the report's mCR and mESM: 12 antipodal candidates per (object,
# ground-truth affordance) verified on the run's own instances, the dataset builder's way.
ground_truth_candidates: 12
# The shipped checkpoint's grasp evaluator picks the 16 poses per query from 64 draws, dropping
# those whose open gripper would contain a cloud point (engine/README.md, "Grasp evaluator").
# `select: [raw, evaluator]` trials the paper's raw draws beside it (about twice the time).
sampler: {name: fast, guidance: 0.2, select: evaluator, oversample: 4}
# The functional test after the shake (function-v1, physics README "Functional test"): pour,
# cut and pound get a test; the grasp-type words' functional success is consistent success.
protocol: {function: {enabled: true}}
