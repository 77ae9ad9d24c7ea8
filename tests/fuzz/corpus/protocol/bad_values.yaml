time_step_s: .inf
close_force_n: -1
shake_cycles: 1.5
name: other
