# The MPI scaling figure (scripts/mpi_scaling.sh, README "Running on a cluster"): a small run on
# the shipped model, one process against mpirun -np 2 on the same machine. 8 procedural objects
# (so 2 ranks get 4 each), 3 queries, 12 poses per pair: 228 trials (cut is asked of knives only).
name: scaling
seed: 23
report: false
objects:
  - generated: {category: mug, count: 3, seed: 401}
  - generated: {category: knife, count: 3, seed: 402}
  - generated: {category: hammer, count: 2, seed: 403}
queries:
  - grasp
  - cut
  - {text: grip, ground_truth: grasp}
poses_per_query: 12
sampler: {name: fast, guidance: 0.2}
