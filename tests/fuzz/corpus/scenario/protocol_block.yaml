name: p
objects: [{generated: {category: mug}}]
queries: [open]
protocol:
  name: shake-v1
  time_step_s: 0.004166666666666667
  solver_iterations: 50
  gravity_m_s2: 9.81
  friction: 1
  spawn_penetration_tolerance_m: 0.001
  close_speed_m_s: 0.1
  close_force_n: 80
  close_timeout_s: 1
  stall_speed_m_s: 0.004
  stall_time_s: 0.04
  squeeze_ramp_s: 0.05
  settle_s: 0.1
  lift_height_m: 0.1
  lift_duration_s: 0.4
  shake_translation_m: 0.03
  shake_rotation_rad: 0.2
  shake_frequency_hz: 4
  shake_cycles: 2
  hold_s: 0.1
  success_max_translation_m: 0.02
  success_max_rotation_rad: 0.35
  unstable_speed_m_s: 20
