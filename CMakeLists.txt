cmake_minimum_required(VERSION 3.16)
project(affordbench VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(AFFORDBENCH_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(AFFORDBENCH_TSAN "Build with ThreadSanitizer (torch-free builds: LibTorch is not instrumented)" OFF)
option(AFFORDBENCH_WITH_TORCH "Build the LibTorch engine and everything that needs it" ON)
# The second physics engine of `affordbench crosscheck` (Debian's libmujoco-dev). Without it the
# command and its tests still exist and say that MuJoCo is missing.
option(AFFORDBENCH_WITH_MUJOCO "Build the MuJoCo referee of affordbench crosscheck" ON)
# MPI scale-out of `affordbench run` (Debian's OpenMPI, libopenmpi-dev). Without it `run --shard`
# and `merge` still work, and a run started by mpirun says that this build has no MPI.
option(AFFORDBENCH_WITH_MPI "Build mpirun support into affordbench run" ON)

add_compile_options(-Wall -Wextra -Wpedantic -Wno-sign-compare)
if(AFFORDBENCH_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(AFFORDBENCH_TSAN)
  if(AFFORDBENCH_SANITIZE OR AFFORDBENCH_WITH_TORCH)
    message(FATAL_ERROR "AFFORDBENCH_TSAN needs AFFORDBENCH_SANITIZE=OFF and AFFORDBENCH_WITH_TORCH=OFF")
  endif()
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(Dependencies)

# Where the binaries find shipped data (assets/, scenarios/) when run from the build tree.
set(AFFORDBENCH_SOURCE_DIR ${CMAKE_CURRENT_SOURCE_DIR})

add_subdirectory(core)
add_subdirectory(metrics)
if(AFFORDBENCH_WITH_TORCH)
  add_subdirectory(engine)
endif()
add_subdirectory(sim)

enable_testing()
add_subdirectory(tests)
add_subdirectory(bench)
