include(GoogleTest)

# One test binary per module folder. Torch-free tests never link LibTorch (each torch-linked
# process pays ~0.8 s at start-up).
function(affordbench_add_tests name folder)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*.cpp)
  if(NOT sources)
    return()
  endif()
  foreach(lib ${ARGN})
    if(lib MATCHES "^affordbench_" AND NOT TARGET ${lib})
      return()  # the module under test is not built
    endif()
  endforeach()
  add_executable(${name} ${sources})
  target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest GTest::gmock GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    AFFORDBENCH_SOURCE_DIR="${AFFORDBENCH_SOURCE_DIR}"
    $<$<TARGET_EXISTS:affordbench>:AFFORDBENCH_EXE="$<TARGET_FILE:affordbench>">)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "AFFORDBENCH_HOME=${AFFORDBENCH_SOURCE_DIR}")
endfunction()

affordbench_add_tests(core_tests core affordbench_core)
affordbench_add_tests(metrics_tests metrics affordbench_metrics affordbench_core)
affordbench_add_tests(sim_tests sim affordbench_sim affordbench_metrics affordbench_core)
# CLI tests run the affordbench binary as a user would; they link nothing heavy.
affordbench_add_tests(cli_tests cli affordbench_core)
if(TARGET cli_tests AND TARGET affordbench)
  add_dependencies(cli_tests affordbench)
endif()
if(TARGET affordbench_engine)
  affordbench_add_tests(engine_tests engine affordbench_engine affordbench_core ${TORCH_LIBRARIES})
endif()
