# engine: 3DAPNet in LibTorch (text encoders, PointNet++, affordance head, pose diffusion,
# checkpoints, training, evaluation). Knows nothing of Bullet (docs/design.md); its metrics are
# metrics_core's (the one implementation of the paper's metrics, torch- and Bullet-free).
file(GLOB AFFORDBENCH_ENGINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(affordbench_engine STATIC ${AFFORDBENCH_ENGINE_SOURCES})
add_library(affordbench::engine ALIAS affordbench_engine)
target_include_directories(affordbench_engine PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(affordbench_engine
  PUBLIC affordbench_core affordbench_metrics_core Eigen3::Eigen
  PRIVATE ${TORCH_LIBRARIES} WordNet::WordNet nlohmann_json::nlohmann_json)
# The fused denoiser's AVX2+FMA kernels (chosen at run time when the CPU has both; the rest of
# the build stays baseline x86-64).
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64|i.86")
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/fused_kernels_avx2.cpp
    PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma")
endif()
