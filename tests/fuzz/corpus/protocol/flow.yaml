{time_step_s: 1.0e-3, solver_iterations: 10, gravity_m_s2: 0}
