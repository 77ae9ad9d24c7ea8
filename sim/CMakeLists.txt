# sim: the Bullet world, the 2F-85 from URDF, objects from meshes, the trial protocol,
# procedural objects and the dataset builder, offscreen rendering (torch-free library), plus
# the runner and the `affordbench` CLI, which compose sim + engine + metrics.
file(GLOB AFFORDBENCH_SIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
if(NOT AFFORDBENCH_SIM_SOURCES)
  return()  # module not written yet
endif()
add_library(affordbench_sim STATIC ${AFFORDBENCH_SIM_SOURCES})
add_library(affordbench::sim ALIAS affordbench_sim)
target_include_directories(affordbench_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(affordbench_sim
  PUBLIC affordbench_core affordbench_metrics Eigen3::Eigen
  PRIVATE deps_bullet urdfdom::urdfdom_model assimp::assimp yaml-cpp
          nlohmann_json::nlohmann_json PkgConfig::OSMESA PNG::PNG)

# The runner and CLI link the engine (LibTorch) when it is built.
file(GLOB AFFORDBENCH_RUNNER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/runner/*.cpp)
file(GLOB AFFORDBENCH_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cpp)
add_executable(affordbench ${AFFORDBENCH_RUNNER_SOURCES} ${AFFORDBENCH_CLI_SOURCES})
target_include_directories(affordbench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/runner ${CMAKE_CURRENT_SOURCE_DIR}/cli)
target_link_libraries(affordbench PRIVATE affordbench_sim affordbench_metrics affordbench_core
  CLI11::CLI11 nlohmann_json::nlohmann_json yaml-cpp Threads::Threads)
target_compile_definitions(affordbench PRIVATE AFFORDBENCH_VERSION="${PROJECT_VERSION}")
if(TARGET affordbench_engine)
  target_link_libraries(affordbench PRIVATE affordbench_engine)
  target_compile_definitions(affordbench PRIVATE AFFORDBENCH_WITH_TORCH=1)
endif()
