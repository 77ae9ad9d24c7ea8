# metrics: affordance, pose and grasp statistics, the SQLite results store and the report
# writers. Works on plain structs: never Bullet, never LibTorch (docs/design.md).
#   affordbench_metrics_core  the paper's metrics (affordance maps: Acc, mAcc, mIoU; poses: mCR,
#                             mESM, and AffordBench's coverage), on core + Eigen only, so that
#                             engine/ (evaluate) and metrics/ (reports, bench) share one
#                             implementation
#   affordbench_metrics       + the contact check and grasp statistics, the store, the reports,
#                             the engine-agreement summary of `affordbench crosscheck`
add_library(affordbench_metrics_core STATIC src/affordance_metrics.cpp src/pose_metrics.cpp
                                            src/ranking_metrics.cpp)
add_library(affordbench::metrics_core ALIAS affordbench_metrics_core)
target_include_directories(affordbench_metrics_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(affordbench_metrics_core PUBLIC affordbench_core Eigen3::Eigen)

add_library(affordbench_metrics STATIC src/bench.cpp src/crosscheck.cpp src/digest.cpp src/grasp_stats.cpp src/merge.cpp src/records.cpp
                                       src/report.cpp src/store.cpp)
add_library(affordbench::metrics ALIAS affordbench_metrics)
target_include_directories(affordbench_metrics PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(affordbench_metrics
  PUBLIC affordbench_metrics_core affordbench_core Eigen3::Eigen
  PRIVATE SQLite::SQLite3 deps_pcl nlohmann_json::nlohmann_json)
