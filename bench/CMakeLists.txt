# Google Benchmark programs (never timed unit tests: machines here are shared and noisy).
file(GLOB AFFORDBENCH_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
foreach(src ${AFFORDBENCH_BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  if(name MATCHES "^engine_" AND NOT TARGET affordbench_engine)
    continue()  # the torch-free (sanitizer) build has no engine
  endif()
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE affordbench_sim affordbench_metrics affordbench_core
    deps_bullet benchmark::benchmark)
  if(name MATCHES "^engine_")
    target_link_libraries(${name} PRIVATE affordbench_engine ${TORCH_LIBRARIES})
  endif()
  target_compile_definitions(${name} PRIVATE AFFORDBENCH_SOURCE_DIR="${AFFORDBENCH_SOURCE_DIR}")
endforeach()
