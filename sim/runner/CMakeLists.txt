# The runner: a scenario end to end, as stages (include/affordbench/runner/stages.h).
#   affordbench_runner_core  every stage but detection: objects, clouds, plans, the store, the
#                            trials, the summary, the report with pictures. No LibTorch, so the
#                            sanitizer builds (scripts/sanitize.sh) test it.
#   affordbench_runner       + the detect stage and RunScenario (the engine).
add_library(affordbench_runner_core STATIC
  src/objects.cpp src/plan.cpp src/run_store.cpp src/ground_truth.cpp src/trials.cpp
  src/summary.cpp src/report_files.cpp)
target_include_directories(affordbench_runner_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(affordbench_runner_core
  PUBLIC affordbench_sim affordbench_metrics affordbench_core
  PRIVATE deps_bullet Threads::Threads)
target_compile_definitions(affordbench_runner_core PRIVATE
  AFFORDBENCH_VERSION="${PROJECT_VERSION}")

if(NOT TARGET affordbench_engine)
  return()  # torch-free build
endif()
# calibration.cpp uses LibTorch directly: the detection calibration's matrix product and the
# LibTorch version of the machine fingerprint.
add_library(affordbench_runner STATIC src/calibration.cpp src/detect.cpp src/runner.cpp)
target_include_directories(affordbench_runner PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(affordbench_runner PUBLIC affordbench_runner_core affordbench_engine
  PRIVATE ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS})
