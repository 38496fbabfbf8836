# The runtime's sources (core, nn, models, map, nav, capi), relative to the repository root: the one
# list behind the topoplan_runtime library (CMakeLists.txt) and the Cortex-M firmware's build of
# it (tests/firmware). TOPOPLAN_RUNTIME_FILE_SOURCES need a file system (platform.h); a bare-metal
# build leaves them out.
set(TOPOPLAN_RUNTIME_SOURCES
  src/core/arena.cpp src/core/crc32.cpp src/core/decimal.cpp src/core/rng.cpp src/core/status.cpp src/core/tpw.cpp
  src/core/worker_pool.cpp
  src/nn/gemm.cpp src/nn/gemm_avx512.cpp src/nn/gru_avx512.cpp src/nn/kernels.cpp
  src/nn/fixed_point.cpp src/nn/fixed_point_tables.cpp src/nn/qkernels_ref.cpp src/nn/qkernels_host.cpp
  src/nn/qkernels_avx2.cpp src/nn/qkernels_neon.cpp
  src/models/conv_stack.cpp src/models/link_classifier.cpp src/models/model_init.cpp
  src/models/model_spec.cpp src/models/observation.cpp src/models/planner_gnn.cpp src/models/planner_int8.cpp src/models/policy.cpp
  src/models/quant_layer.cpp src/models/conv_int8.cpp
  src/map/edge_calibration.cpp src/map/planner_kind.cpp src/map/symbolic_planners.cpp src/map/topo_map.cpp
  src/nav/link_map.cpp src/nav/navigator.cpp src/nav/plan.cpp
  capi/topoplan.cpp)
set(TOPOPLAN_RUNTIME_FILE_SOURCES src/core/file_io.cpp)
# Sources whose float arithmetic must round every operation on its own on every target (no fused
# multiply-add contraction, which GCC does by default on x86-64-v3 and AArch64; newlib's fma() on
# Cortex-M is not fused either): the integer engine's float-to-int8 rule (fixed::quantize_s8_ref)
# and its host paths (AVX-512, AVX2 and NEON: GCC would fuse the intrinsics' multiplies and adds too). Their
# other code is integer. The edge calibration feeds the int8 planner's input, so it is here too. Each build
# of the runtime sets -ffp-contract=off on them.
set(TOPOPLAN_RUNTIME_NO_CONTRACT_SOURCES src/nn/qkernels_ref.cpp src/nn/qkernels_host.cpp src/nn/qkernels_avx2.cpp
  src/nn/qkernels_neon.cpp src/map/edge_calibration.cpp)
