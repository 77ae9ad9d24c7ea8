name: meshes
seed: 3
threads: 2
model: model.abck
out: runs/meshes
report: false
objects:
  - mesh: {file: mesh.obj, id: cup, scale: 0.001, density: 300, labels: labels.ply, category: mug}
  - mesh:
      file: mesh.obj
      id: cup2
  - generated: {category: knife, count: 2, seed: 9}
queries:
  - grasp
  - {text: hold the handle, ground_truth: grasp}
poses_per_query: 4
sampler: {name: ddpm, steps: 1000, guidance: 0}
