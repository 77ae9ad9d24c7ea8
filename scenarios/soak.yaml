# The crash-and-resume soak's scenario (scripts/soak.sh, tests/soak/README.md): new instances
# and three queries on the shipped model; minutes uninterrupted on 1 thread (528 s on a loaded
# 2-core machine), so that 20 SIGKILLs at random moments land in start-up and detection (20
# objects), mid-trials (10304 trials) and near the end.
name: soak
seed: 17
objects:
  - generated: {category: mug, count: 6, seed: 301}
  - generated: {category: knife, count: 6, seed: 302}
  - generated: {category: bottle, count: 4, seed: 303}
  - generated: {category: hammer, count: 4, seed: 304}
queries:
  - grasp
  - cut
  - {text: grip, ground_truth: grasp}
poses_per_query: 224
sampler: {name: ddim, steps: 30, guidance: 0.2}
