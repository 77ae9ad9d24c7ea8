# metrics: affordance, pose and grasp statistics, the SQLite results store and the report
# writers. Works on plain structs: never Bullet, never LibTorch (DESIGN.md).
file(GLOB AFFORDBENCH_METRICS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
if(NOT AFFORDBENCH_METRICS_SOURCES)
  return()  # module not written yet
endif()
add_library(affordbench_metrics STATIC ${AFFORDBENCH_METRICS_SOURCES})
add_library(affordbench::metrics ALIAS affordbench_metrics)
target_include_directories(affordbench_metrics PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(affordbench_metrics
  PUBLIC affordbench_core Eigen3::Eigen
  PRIVATE SQLite::SQLite3 deps_pcl nlohmann_json::nlohmann_json PNG::PNG)
