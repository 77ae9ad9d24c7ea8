// The fused denoiser and evaluator kernels compiled with AVX2 + FMA (engine/CMakeLists.txt), used
// only when the CPU has both (fused_kernels_generic.cpp). Eigen's namespace is renamed here so that
// none of its inline functions compiled with AVX2 can be picked by the linker for the generic code.
#define Eigen EigenAvx2Fma
#define FUSED_KERNEL_NAMESPACE avx2
#include "fused_evaluator_kernels.inc"
#include "fused_kernels.inc"
