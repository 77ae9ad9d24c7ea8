include(GoogleTest)

# An optional part that is not built (the engine in the torch-free sanitizer build, a missing
# baseline) shows as a skipped test naming what is missing, never as tests that silently vanish.
function(affordbench_skipped_test name reason)
  add_test(NAME ${name} COMMAND sh -c "echo 'skipped: ${reason}'; exit 77")
  set_tests_properties(${name} PROPERTIES SKIP_RETURN_CODE 77)
  message(STATUS "${name}: skipped (${reason})")
endfunction()

# One test binary per folder, linking only the component it tests. Torch-free binaries never
# link LibTorch (each torch-linked process pays ~0.8 s at start-up).
function(affordbench_add_tests folder)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*.cpp)
  foreach(lib ${ARGN})
    if(lib MATCHES "^affordbench_" AND NOT TARGET ${lib})
      affordbench_skipped_test(${folder}_tests.NotBuilt "${lib} is not in this build")
      return()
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
# White-box tests of the Bullet realisation (the fast box-hull contact test).
target_include_directories(physics_tests PRIVATE ${AFFORDBENCH_SOURCE_DIR}/sim/src/physics)
target_link_libraries(physics_tests PRIVATE deps_bullet)
affordbench_add_tests(dataset affordbench_sim_dataset)
# White-box: the restricted unpickler is private to the 3DAP import.
target_include_directories(dataset_tests PRIVATE ${AFFORDBENCH_SOURCE_DIR}/sim/src/dataset)
affordbench_add_tests(render affordbench_sim_render)
affordbench_add_tests(scenario affordbench_sim_scenario)
affordbench_add_tests(runner affordbench_runner_core)
affordbench_add_tests(crosscheck affordbench_sim_crosscheck)
affordbench_add_tests(engine affordbench_engine ${TORCH_LIBRARIES})
affordbench_add_tests(runner_engine affordbench_runner)
# CLI tests run the affordbench binary as a user would; they link nothing heavy.
if(NOT TARGET affordbench)
  affordbench_skipped_test(cli_tests.NotBuilt "the affordbench CLI is not in this build (it needs LibTorch)")
else()
  affordbench_add_tests(cli affordbench_core)
  add_dependencies(cli_tests affordbench)
  if(TARGET mujoco::mujoco)
    target_compile_definitions(cli_tests PRIVATE AFFORDBENCH_HAVE_MUJOCO=1)
  endif()
  if(MPIEXEC_EXECUTABLE)  # the MPI tests skip visibly without mpirun or an MPI build
    target_compile_definitions(cli_tests PRIVATE AFFORDBENCH_MPIEXEC="${MPIEXEC_EXECUTABLE}")
  endif()
endif()

# The regression benchmark on the shipped model (scenarios/ci-smoke.yaml against its committed
# baseline). Serial, so that its speed is not measured under the other tests. --tolerance 2: the
# project's CI machine is shared with other jobs, whose load changes during a run
# (scenarios/README.md: the gated ratios varied up to 1.14x at a steady load).
set(ci_smoke_baseline ${AFFORDBENCH_SOURCE_DIR}/scenarios/ci-smoke.baseline.json)
if(NOT TARGET affordbench)
  affordbench_skipped_test(CiSmoke.BenchAgainstCommittedBaseline
    "the affordbench CLI is not in this build (it needs LibTorch)")
elseif(NOT EXISTS ${ci_smoke_baseline})
  affordbench_skipped_test(CiSmoke.BenchAgainstCommittedBaseline "${ci_smoke_baseline} is missing")
else()
  add_test(NAME CiSmoke.BenchAgainstCommittedBaseline
    COMMAND affordbench bench ${AFFORDBENCH_SOURCE_DIR}/scenarios/ci-smoke.yaml
            --baseline ${ci_smoke_baseline} --tolerance 2 --quiet)
  set_tests_properties(CiSmoke.BenchAgainstCommittedBaseline PROPERTIES RUN_SERIAL TRUE
    TIMEOUT 900 ENVIRONMENT "AFFORDBENCH_HOME=${AFFORDBENCH_SOURCE_DIR}")
endif()
