name: a
objects:
  - &o {generated: {category: mug}}
  - *o
queries: [grasp]
