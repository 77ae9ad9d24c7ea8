{name: f, objects: [{generated: {category: pan, count: 1}}], queries: ["pour", {text: "wrap grasp"}], sampler: {steps: 5}}
