include(GoogleTest)

# One test binary per folder, linking only the component it tests, so a half-written
# component never breaks another's tests. Torch-free binaries never link LibTorch (each
# torch-linked process pays ~0.8 s at start-up).
function(affordbench_add_tests folder)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*.cpp)
  if(NOT sources)
    return()
  endif()
  foreach(lib ${ARGN})
    if(lib MATCHES "^affordbench_" AND NOT TARGET ${lib})
      return()  # the component under test is not built
    endif()
  endforeach()
  set(name ${folder}_tests)
  add_executable(${name} ${sources})
  target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest GTest::gmock GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE AFFORDBENCH_SOURCE_DIR="${AFFORDBENCH_SOURCE_DIR}")
  if(TARGET affordbench)
    target_compile_definitions(${name} PRIVATE AFFORDBENCH_EXE="$<TARGET_FILE:affordbench>")
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "AFFORDBENCH_HOME=${AFFORDBENCH_SOURCE_DIR}")
endfunction()

affordbench_add_tests(core affordbench_core)
affordbench_add_tests(metrics affordbench_metrics)
affordbench_add_tests(objects affordbench_sim_objects)
affordbench_add_tests(physics affordbench_sim_physics)
if(TARGET physics_tests)
  # White-box tests of the Bullet realisation (the fast box-hull contact test).
  target_include_directories(physics_tests PRIVATE ${AFFORDBENCH_SOURCE_DIR}/sim/src/physics)
  target_link_libraries(physics_tests PRIVATE deps_bullet)
endif()
affordbench_add_tests(dataset affordbench_sim_dataset)
affordbench_add_tests(render affordbench_sim_render)
affordbench_add_tests(scenario affordbench_sim_scenario)
affordbench_add_tests(runner affordbench_runner_core)
affordbench_add_tests(crosscheck affordbench_sim_crosscheck)
affordbench_add_tests(engine affordbench_engine ${TORCH_LIBRARIES})
affordbench_add_tests(runner_engine affordbench_runner)
# CLI tests run the affordbench binary as a user would; they link nothing heavy.
if(TARGET affordbench)
  affordbench_add_tests(cli affordbench_core)
  if(TARGET cli_tests)
    add_dependencies(cli_tests affordbench)
    if(TARGET mujoco::mujoco)
      target_compile_definitions(cli_tests PRIVATE AFFORDBENCH_HAVE_MUJOCO=1)
    endif()
  endif()
endif()

# The regression benchmark on the shipped model (scenarios/ci-smoke.yaml against its committed
# baseline). Serial, so that its speed is not measured under the other tests. --tolerance 2: the
# project's CI machine is shared with other jobs, whose load changes during a run
# (scenarios/README.md: the gated ratios varied up to 1.14x at a steady load).
if(TARGET affordbench AND EXISTS ${AFFORDBENCH_SOURCE_DIR}/scenarios/ci-smoke.baseline.json)
  add_test(NAME CiSmoke.BenchAgainstCommittedBaseline
    COMMAND affordbench bench ${AFFORDBENCH_SOURCE_DIR}/scenarios/ci-smoke.yaml
            --baseline ${AFFORDBENCH_SOURCE_DIR}/scenarios/ci-smoke.baseline.json --tolerance 2
            --quiet)
  set_tests_properties(CiSmoke.BenchAgainstCommittedBaseline PROPERTIES RUN_SERIAL TRUE
    TIMEOUT 900 ENVIRONMENT "AFFORDBENCH_HOME=${AFFORDBENCH_SOURCE_DIR}")
endif()
