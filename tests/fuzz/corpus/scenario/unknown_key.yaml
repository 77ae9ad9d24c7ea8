name: u
objectz: []
queries: [grasp]
