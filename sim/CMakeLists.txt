# sim: everything that touches Bullet, meshes or pixels, as component libraries, plus the
# runner (runner/, libraries that compose sim + engine + metrics) and the `affordbench` CLI.
#   affordbench_sim_objects  meshes (assimp), convex decomposition, mass properties,
#                            procedural objects with affordance parts
#   affordbench_sim_physics  the 2F-85 from URDF (urdfdom), Bullet world, shake-v1 trials
#   affordbench_sim_dataset  labelled clouds, antipodal candidates, the dataset builder, 3DAP import
#   affordbench_sim_render   OSMesa offscreen pictures for reports
#   affordbench_sim_scenario scenario files (YAML schema, validation)
#   affordbench_sim_crosscheck the MuJoCo referee (generated 2F-85 MJCF, the same protocol);
#                            knows nothing of Bullet; without MuJoCo it reports itself missing
#   affordbench_sim          all of the above (INTERFACE)
set(AFFORDBENCH_SIM_INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/include)
add_library(affordbench_sim INTERFACE)
add_library(affordbench::sim ALIAS affordbench_sim)

function(affordbench_sim_component name folder)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/${folder}/*.cpp)
  add_library(${name} STATIC ${sources})
  target_include_directories(${name} PUBLIC ${AFFORDBENCH_SIM_INCLUDE}
                                     PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src/${folder})
  target_link_libraries(${name} PUBLIC affordbench_core Eigen3::Eigen ${ARGN})
  target_link_libraries(affordbench_sim INTERFACE ${name})
endfunction()

affordbench_sim_component(affordbench_sim_objects objects
  PRIVATE assimp::assimp deps_bullet nlohmann_json::nlohmann_json)
affordbench_sim_component(affordbench_sim_physics physics
  PUBLIC affordbench_sim_objects PRIVATE deps_bullet urdfdom::urdfdom_model yaml-cpp
  nlohmann_json::nlohmann_json)
affordbench_sim_component(affordbench_sim_dataset dataset
  PUBLIC affordbench_sim_physics affordbench_sim_objects affordbench_metrics
  PRIVATE deps_bullet nlohmann_json::nlohmann_json affordbench_sim_render)
affordbench_sim_component(affordbench_sim_scenario scenario
  PUBLIC affordbench_sim_physics PRIVATE yaml-cpp)
# The depth camera thins its points with PCL's voxel grid (pcl_filters, not in deps_pcl).
find_library(PCL_filters_LIBRARY pcl_filters REQUIRED)
affordbench_sim_component(affordbench_sim_render render
  PUBLIC affordbench_sim_objects PRIVATE PkgConfig::OSMESA PNG::PNG deps_pcl ${PCL_filters_LIBRARY})

# The MuJoCo referee: always a library, with the MuJoCo trial or, in a build without MuJoCo,
# functions that say so (MujocoAvailable() false).
set(crosscheck_dir ${CMAKE_CURRENT_SOURCE_DIR}/src/crosscheck)
if(TARGET mujoco::mujoco)
  add_library(affordbench_sim_crosscheck STATIC ${crosscheck_dir}/mjcf.cpp
              ${crosscheck_dir}/box_hull_contact.cpp ${crosscheck_dir}/mujoco_trial.cpp)
  target_link_libraries(affordbench_sim_crosscheck PRIVATE mujoco::mujoco)
else()
  add_library(affordbench_sim_crosscheck STATIC ${crosscheck_dir}/mjcf.cpp
              ${crosscheck_dir}/box_hull_contact.cpp ${crosscheck_dir}/mujoco_missing.cpp)
endif()
target_include_directories(affordbench_sim_crosscheck PUBLIC ${AFFORDBENCH_SIM_INCLUDE}
                           PRIVATE ${crosscheck_dir})
target_link_libraries(affordbench_sim_crosscheck PUBLIC affordbench_sim_physics
                      affordbench_sim_objects affordbench_core Eigen3::Eigen)
target_link_libraries(affordbench_sim INTERFACE affordbench_sim_crosscheck)

add_subdirectory(runner)

# The `affordbench` CLI: one TU per command family, a thin layer over the runner.
if(NOT TARGET affordbench_runner)
  return()  # the CLI needs the engine (not in the torch-free sanitizer build)
endif()
file(GLOB AFFORDBENCH_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cpp)
add_executable(affordbench ${AFFORDBENCH_CLI_SOURCES})
target_include_directories(affordbench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cli)
target_link_libraries(affordbench PRIVATE affordbench_runner affordbench_sim affordbench_engine
  affordbench_metrics affordbench_core CLI11::CLI11 nlohmann_json::nlohmann_json yaml-cpp
  Threads::Threads)
target_compile_definitions(affordbench PRIVATE AFFORDBENCH_VERSION="${PROJECT_VERSION}")
# MPI glue lives only in cli/mpi_run.cpp (the runner and metrics know nothing of MPI).
if(AFFORDBENCH_WITH_MPI AND TARGET MPI::MPI_CXX)
  target_link_libraries(affordbench PRIVATE MPI::MPI_CXX)
  target_compile_definitions(affordbench PRIVATE AFFORDBENCH_HAVE_MPI=1)
endif()
