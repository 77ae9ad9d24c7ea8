name: [1]
seed: -1
threads: x
objects: {}
queries: 3
