# core: plain types shared by every module (errors, poses, seeding, progress, files, the
# point-cloud and dataset formats). Depends on Eigen only, so engine/ and metrics/ may use it.
file(GLOB AFFORDBENCH_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(affordbench_core STATIC ${AFFORDBENCH_CORE_SOURCES})
add_library(affordbench::core ALIAS affordbench_core)
target_include_directories(affordbench_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(affordbench_core PUBLIC Eigen3::Eigen Threads::Threads PRIVATE nlohmann_json::nlohmann_json)
target_compile_definitions(affordbench_core PRIVATE
  AFFORDBENCH_SOURCE_DIR="${AFFORDBENCH_SOURCE_DIR}")
set_target_properties(affordbench_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
