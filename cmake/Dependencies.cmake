# Every third-party dependency, found once, exposed as a target. Gotchas from shared/deps.md:
# FindBullet (module) has absolute paths, BulletConfig does not; PCL is linked lean to avoid
# PCLConfig's VTK/MPI breakage; yaml-cpp 0.7 has no namespace; WordNet has no CMake config.

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)

find_package(Bullet REQUIRED)
add_library(deps_bullet INTERFACE)
target_include_directories(deps_bullet SYSTEM INTERFACE ${BULLET_INCLUDE_DIRS})
target_link_libraries(deps_bullet INTERFACE ${BULLET_LIBRARIES})

find_package(urdfdom REQUIRED)
find_package(assimp REQUIRED)

find_package(Boost REQUIRED COMPONENTS filesystem iostreams)
find_path(PCL_INCLUDE_DIR pcl/point_types.h PATH_SUFFIXES pcl-1.13 REQUIRED)
add_library(deps_pcl INTERFACE)
foreach(c common kdtree search)
  find_library(PCL_${c}_LIBRARY pcl_${c} REQUIRED)
  target_link_libraries(deps_pcl INTERFACE ${PCL_${c}_LIBRARY})
endforeach()
find_library(FLANN_CPP_LIBRARY flann_cpp)
if(FLANN_CPP_LIBRARY)
  target_link_libraries(deps_pcl INTERFACE ${FLANN_CPP_LIBRARY})
endif()
target_include_directories(deps_pcl SYSTEM INTERFACE ${PCL_INCLUDE_DIR})
target_link_libraries(deps_pcl INTERFACE Eigen3::Eigen Boost::filesystem)

find_package(PkgConfig REQUIRED)
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)
find_package(PNG REQUIRED)

if(AFFORDBENCH_WITH_TORCH)
  find_package(Torch REQUIRED)
  find_path(WORDNET_INCLUDE_DIR wn.h REQUIRED)
  find_library(WORDNET_LIBRARY wordnet REQUIRED)
  add_library(WordNet::WordNet UNKNOWN IMPORTED)
  set_target_properties(WordNet::WordNet PROPERTIES IMPORTED_LOCATION "${WORDNET_LIBRARY}"
                        INTERFACE_INCLUDE_DIRECTORIES "${WORDNET_INCLUDE_DIR}")
endif()

if(AFFORDBENCH_WITH_MUJOCO)
  find_package(mujoco CONFIG QUIET)
  if(mujoco_FOUND)
    message(STATUS "MuJoCo ${mujoco_VERSION}: the crosscheck referee is built")
  else()
    message(WARNING "MuJoCo (libmujoco-dev) not found: `affordbench crosscheck` will report that "
                    "it is missing, and its tests will skip. Run scripts/setup.sh to install it.")
  endif()
else()
  message(STATUS "AFFORDBENCH_WITH_MUJOCO=OFF: `affordbench crosscheck` will report MuJoCo "
                 "missing and its tests will skip")
endif()

if(AFFORDBENCH_WITH_MPI)
  find_package(MPI COMPONENTS CXX QUIET)
  if(MPI_CXX_FOUND)
    message(STATUS "MPI ${MPI_CXX_VERSION} (${MPIEXEC_EXECUTABLE}): mpirun -np N affordbench run "
                   "is built")
  else()
    message(WARNING "MPI (libopenmpi-dev) not found: affordbench is built WITHOUT MPI; under "
                    "mpirun it refuses to run, and its MPI tests skip. run --shard K/N and merge "
                    "still work. Run scripts/setup.sh to install it.")
  endif()
else()
  message(STATUS "AFFORDBENCH_WITH_MPI=OFF: affordbench is built without MPI (run --shard and "
                 "merge still work)")
endif()
