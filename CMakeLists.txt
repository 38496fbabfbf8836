cmake_minimum_required(VERSION 3.25)
# the one version: the macros of the C header (what a C user compiles against), read here
file(STRINGS ${CMAKE_CURRENT_SOURCE_DIR}/capi/topoplan.h version_lines REGEX "^#define TOPOPLAN_VERSION_(MAJOR|MINOR|PATCH) ")
foreach(line ${version_lines})
  string(REGEX MATCH "^#define TOPOPLAN_VERSION_([A-Z]+) ([0-9]+)" _ "${line}")
  set(TOPOPLAN_VERSION_${CMAKE_MATCH_1} ${CMAKE_MATCH_2})
endforeach()
project(topoplan VERSION ${TOPOPLAN_VERSION_MAJOR}.${TOPOPLAN_VERSION_MINOR}.${TOPOPLAN_VERSION_PATCH} LANGUAGES C CXX)

# ---- options ---------------------------------------------------------------------------------
option(TOPOPLAN_NATIVE   "Optimise for the build machine (-march=native); off = portable x86-64-v3 (AVX2/FMA)" OFF)
option(TOPOPLAN_PORTABLE_BASELINE "With TOPOPLAN_NATIVE off, target plain x86-64 instead of x86-64-v3" OFF)
option(TOPOPLAN_WITH_DNNL "Use oneDNN as the host GEMM backend when found" ON)
option(TOPOPLAN_BUILD_OFFLINE "Build the simulator, visualisation and trainer (needs urdfdom, OpenCV)" ON)
option(TOPOPLAN_BUILD_TESTS "Build the GoogleTest suites" ON)
option(TOPOPLAN_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(TOPOPLAN_SANITIZE "Build with address + undefined sanitizers" OFF)
option(TOPOPLAN_FUZZ "Build the libFuzzer targets (clang; everything gets -fsanitize=fuzzer-no-link)" OFF)
option(TOPOPLAN_TSAN "Build with the thread sanitizer (not with TOPOPLAN_SANITIZE)" OFF)
set(TOPOPLAN_WITH_MPI AUTO CACHE STRING "MPI for the offline side (gen-data, gen-graphs, train-* under mpirun): AUTO (on when found), ON or OFF")
set_property(CACHE TOPOPLAN_WITH_MPI PROPERTY STRINGS AUTO ON OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

# every executable and library lands in build/bin and build/lib
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")
set(CMAKE_C_FLAGS_RELEASE "-O3 -DNDEBUG")
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  if(TOPOPLAN_NATIVE)
    set(TOPOPLAN_ARCH_FLAGS -march=native)
  elseif(NOT TOPOPLAN_PORTABLE_BASELINE)
    set(TOPOPLAN_ARCH_FLAGS -march=x86-64-v3)
  endif()
elseif(TOPOPLAN_NATIVE)
  set(TOPOPLAN_ARCH_FLAGS -mcpu=native)
endif()
add_compile_options(${TOPOPLAN_ARCH_FLAGS} -Wall -Wextra)
# link only the shared libraries a binary uses: the command line starts 2x faster without the
# ~150 libraries that OpenCV's unused modules would otherwise load
add_link_options(-Wl,--as-needed)
if(TOPOPLAN_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(TOPOPLAN_TSAN)
  if(TOPOPLAN_SANITIZE)
    message(FATAL_ERROR "TOPOPLAN_TSAN and TOPOPLAN_SANITIZE exclude each other")
  endif()
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()
if(TOPOPLAN_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "TOPOPLAN_FUZZ needs clang (libFuzzer): -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
include(tools/cmake/dnnl.cmake)
message(STATUS "topoplan ${PROJECT_VERSION}: GEMM backends: Eigen on, oneDNN ${TOPOPLAN_DNNL_HOW}")
message(STATUS "topoplan: arch flags '${TOPOPLAN_ARCH_FLAGS}'; offline side (simulator, trainer, CLI) ${TOPOPLAN_BUILD_OFFLINE}")

# ---- runtime: core, nn, models, map, nav, capi (Eigen only; oneDNN optional) -------------------
include(tools/cmake/runtime_sources.cmake)
add_library(topoplan_runtime STATIC ${TOPOPLAN_RUNTIME_SOURCES} ${TOPOPLAN_RUNTIME_FILE_SOURCES})
set_source_files_properties(${TOPOPLAN_RUNTIME_NO_CONTRACT_SOURCES} PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
if(TOPOPLAN_HAVE_DNNL)
  target_sources(topoplan_runtime PRIVATE src/nn/gemm_dnnl.cpp)
  target_link_libraries(topoplan_runtime PRIVATE DNNL::dnnl)
  # the GEMM interface reports the backend in its public header
  target_compile_definitions(topoplan_runtime PUBLIC TOPOPLAN_HAVE_DNNL=1)
endif()
target_include_directories(topoplan_runtime PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/capi>
  $<INSTALL_INTERFACE:include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(topoplan_runtime PUBLIC Eigen3::Eigen Threads::Threads)
# Eigen keeps a product's packing buffers on the stack up to this size instead of the heap: its
# blocking sizes follow the CPU's caches, and with SSE-only kernels (the embedded preset's baseline
# x86-64) a policy conv's buffers pass the default 128 KB, which made every step allocate
target_compile_definitions(topoplan_runtime PUBLIC EIGEN_DONT_PARALLELIZE EIGEN_STACK_ALLOCATION_LIMIT=1048576)

# ---- the installable runtime (README "Using the library"): libtopoplan.a (C and C++ API) and
# libtopoplan.so (the C API: only tp_* symbols, tools/cmake/topoplan.map), one version ---------
# 0.x minors change the ABI: the SONAME carries major.minor until 1.0, then the major alone
if(PROJECT_VERSION_MAJOR EQUAL 0)
  set(TOPOPLAN_SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
else()
  set(TOPOPLAN_SOVERSION ${PROJECT_VERSION_MAJOR})
endif()
set_target_properties(topoplan_runtime PROPERTIES OUTPUT_NAME topoplan EXPORT_NAME topoplan_static)
# (every object comes from the runtime's archive; CMake wants a source of the target's own)
file(CONFIGURE OUTPUT ${CMAKE_BINARY_DIR}/topoplan_shared.c CONTENT "/* libtopoplan.so: the runtime's archive, whole */\n")
add_library(topoplan_shared SHARED ${CMAKE_BINARY_DIR}/topoplan_shared.c)
target_link_libraries(topoplan_shared PRIVATE $<LINK_LIBRARY:WHOLE_ARCHIVE,topoplan_runtime>)
target_include_directories(topoplan_shared INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/capi> $<INSTALL_INTERFACE:include>)
target_link_options(topoplan_shared PRIVATE -Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/tools/cmake/topoplan.map)
if(NOT TOPOPLAN_SANITIZE AND NOT TOPOPLAN_TSAN AND NOT TOPOPLAN_FUZZ)
  target_link_options(topoplan_shared PRIVATE -Wl,--no-undefined)  # (sanitizer runtimes come with the program)
endif()
set_target_properties(topoplan_shared PROPERTIES OUTPUT_NAME topoplan EXPORT_NAME topoplan
  VERSION ${PROJECT_VERSION} SOVERSION ${TOPOPLAN_SOVERSION}
  LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tools/cmake/topoplan.map)
include(tools/cmake/install.cmake)

# ---- offline side: data (JSON, graph sets), sim (urdfdom, libpng), viz (OpenCV), train ---------
if(TOPOPLAN_BUILD_OFFLINE)
  find_package(urdfdom REQUIRED)
  find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio)
  find_package(nlohmann_json 3 REQUIRED)
  find_package(PNG REQUIRED)
  find_library(TINYXML2_LIBRARY NAMES tinyxml2 REQUIRED)

  # graph files (JSON and compact binary) shared by the CLI, the dataset tools and the trainer, and
  # the offline side's directory creation
  add_library(topoplan_data STATIC src/data/directories.cpp src/data/exploration_set.cpp src/data/graph.cpp
              src/data/safetensors.cpp)
  target_include_directories(topoplan_data PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_link_libraries(topoplan_data PUBLIC topoplan_runtime nlohmann_json::nlohmann_json)

  # the ranks of a distributed job (src/dist/communicator.h): the single process always, MPI when
  # found (Debian's Open MPI); the offline side only, the runtime never links it
  set(TOPOPLAN_HAVE_MPI OFF)
  set(mpi_why "disabled")
  if(TOPOPLAN_WITH_MPI STREQUAL "AUTO" AND (TOPOPLAN_SANITIZE OR TOPOPLAN_TSAN OR TOPOPLAN_FUZZ))
    # (not tried: Open MPI's own allocations at exit would fail LeakSanitizer's check; ON forces it)
    set(mpi_why "AUTO is off in sanitizer builds")
  elseif(NOT TOPOPLAN_WITH_MPI STREQUAL "OFF")
    find_package(MPI COMPONENTS C)
    set(mpi_why "not found: apt-get install libopenmpi-dev openmpi-bin")
    if(MPI_C_FOUND)
      set(TOPOPLAN_HAVE_MPI ON)
    elseif(TOPOPLAN_WITH_MPI STREQUAL "ON")
      message(FATAL_ERROR "TOPOPLAN_WITH_MPI=ON but no MPI was found (apt-get install libopenmpi-dev openmpi-bin)")
    endif()
  endif()
  add_library(topoplan_dist STATIC src/dist/communicator.cpp src/dist/ordered_sum.cpp)
  target_include_directories(topoplan_dist PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_link_libraries(topoplan_dist PUBLIC topoplan_runtime)
  if(TOPOPLAN_HAVE_MPI)
    target_sources(topoplan_dist PRIVATE src/dist/mpi_communicator.cpp)
    target_link_libraries(topoplan_dist PRIVATE MPI::MPI_C)
    # the C API from C++: no MPI C++ bindings (removed from the standard; they need libmpi_cxx)
    target_compile_definitions(topoplan_dist PRIVATE TOPOPLAN_HAVE_MPI=1 OMPI_SKIP_MPICXX=1 MPICH_SKIP_MPICXX=1)
    message(STATUS "topoplan: MPI on (MPI ${MPI_C_VERSION}, mpiexec ${MPIEXEC_EXECUTABLE}): gen-graphs, gen-data, train-planner and train-link run under mpirun")
  else()
    message(STATUS "topoplan: MPI off (TOPOPLAN_WITH_MPI=${TOPOPLAN_WITH_MPI}: ${mpi_why}): single-process only")
  endif()

  add_library(topoplan_sim STATIC
    src/sim/agents.cpp src/sim/apartment.cpp src/sim/edge_noise.cpp src/sim/env.cpp src/sim/exploration_data.cpp
    src/sim/exploration_dataset.cpp src/sim/exploration_dataset_ranks.cpp src/sim/exploration_eval.cpp src/sim/explore.cpp src/sim/learned_map.cpp
    src/sim/floorplan.cpp src/sim/ground_truth.cpp src/sim/image_goal_encoder.cpp src/sim/nav_episode.cpp src/sim/nav_setup.cpp src/sim/nav_world.cpp src/sim/png_io.cpp src/sim/policy_explorer.cpp
    src/sim/renderer.cpp src/sim/robot.cpp src/sim/throughput.cpp src/sim/world.cpp)
  target_include_directories(topoplan_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src PRIVATE ${urdfdom_INCLUDE_DIRS})
  # data: maps built from exploration become graph files (sim/explore.h)
  target_link_libraries(topoplan_sim PUBLIC topoplan_runtime topoplan_data topoplan_dist PRIVATE ${urdfdom_LIBRARIES} ${TINYXML2_LIBRARY} PNG::PNG)
  # same bits on every machine (worlds, labels, images): no fused multiply-add contraction, so a
  # baseline x86-64 build and an FMA build compute identically (an explicit fma() stays fused)
  target_compile_options(topoplan_sim PRIVATE -ffp-contract=off)

  # pictures: simulator drawings, episode panels and videos (draw, episode_draw), PNG line plots of
  # training and evaluation (plot)
  add_library(topoplan_viz STATIC src/viz/draw.cpp src/viz/episode_draw.cpp src/viz/plan_draw.cpp src/viz/plot.cpp)
  target_include_directories(topoplan_viz PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src ${OpenCV_INCLUDE_DIRS})
  target_link_libraries(topoplan_viz PUBLIC topoplan_sim ${OpenCV_LIBS})

  # the trainer: autodiff, optimiser, planner training, metrics, synthetic graphs; no pictures
  # (its commands draw curves through topoplan_viz), no OpenCV. Public headers include the
  # runtime's (models, GEMM), tp::data's graphs and <thread>; oneDNN stays behind the runtime's
  # GEMM interface.
  add_library(topoplan_train STATIC
    src/train/autograd.cpp src/train/bootstrap.cpp src/train/checkpoint_io.cpp src/train/conv_stack_tape.cpp src/train/data_parallel.cpp src/train/exploration_stats.cpp src/train/link_eval.cpp
    src/train/link_metrics.cpp src/train/link_train.cpp src/train/link_trainer.cpp src/train/model_params.cpp
    src/train/learned_graphs.cpp src/train/optim.cpp src/train/planner_eval.cpp src/train/planner_export.cpp
    src/train/planner_graph_set.cpp src/train/planner_metrics.cpp src/train/planner_quantize.cpp src/train/planner_report.cpp src/train/planner_train.cpp
    src/train/edge_calibration_fit.cpp src/train/planner_trainer.cpp src/train/planner_warm_start.cpp src/train/synthetic_graph_set.cpp src/train/synthetic_graphs.cpp)
  target_include_directories(topoplan_train PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
  # the simulator (PRIVATE) for the edge-noise model the synthetic graphs share with explored maps
  target_link_libraries(topoplan_train PUBLIC topoplan_data topoplan_dist topoplan_runtime Threads::Threads
                        PRIVATE topoplan_sim Eigen3::Eigen)

  # reinforcement learning: the policy on the tape, PPO on the batched simulator, point-goal
  # evaluation, the int8 link classifier's and policy's quantizer (calibrated in the simulator)
  # (its own library: the simulator is a public dependency here)
  add_library(topoplan_rl STATIC
    src/train/conv_quantize.cpp src/train/policy_eval.cpp src/train/policy_tape.cpp src/train/ppo_loss.cpp src/train/ppo_rollout.cpp
    src/train/ppo_trainer.cpp)
  target_include_directories(topoplan_rl PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_link_libraries(topoplan_rl PUBLIC topoplan_train topoplan_sim topoplan_data topoplan_runtime Threads::Threads)

  # ---- the topoplan command line: one program, a file per subcommand ---------------------------
  # an offline tool: a runtime-only build (the `embedded` preset) builds libraries and examples
  add_executable(topoplan
    tools/topoplan/checkpoint_resume.cpp tools/topoplan/cli.cpp tools/topoplan/link_report.cpp tools/topoplan/model_check.cpp tools/topoplan/nav_cli.cpp tools/topoplan/planner_pictures.cpp tools/topoplan/policy_report.cpp tools/topoplan/training_job.cpp tools/topoplan/run_log.cpp
    tools/topoplan/cmd_bench.cpp tools/topoplan/cmd_convert.cpp tools/topoplan/cmd_demo.cpp
    tools/topoplan/cmd_eval_link.cpp tools/topoplan/cmd_eval_nav.cpp tools/topoplan/cmd_eval_policy.cpp tools/topoplan/cmd_eval_planner.cpp tools/topoplan/cmd_gen_data.cpp tools/topoplan/cmd_gen_graphs.cpp tools/topoplan/cmd_init.cpp
    tools/topoplan/cmd_inspect.cpp tools/topoplan/cmd_link_graphs.cpp tools/topoplan/cmd_plan.cpp tools/topoplan/cmd_quantize.cpp tools/topoplan/cmd_sim.cpp
    tools/topoplan/cmd_train_link.cpp tools/topoplan/cmd_train_planner.cpp tools/topoplan/cmd_train_policy.cpp)
  target_include_directories(topoplan PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src ${CMAKE_CURRENT_SOURCE_DIR}/tools)
  target_link_libraries(topoplan PRIVATE topoplan_runtime topoplan_data topoplan_dist topoplan_sim topoplan_viz topoplan_train topoplan_rl)
  # `topoplan demo` finds the shipped weights in the source tree it was built from
  target_compile_definitions(topoplan PRIVATE TOPOPLAN_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
endif()

# ---- examples --------------------------------------------------------------------------------
add_executable(plan_c examples/plan_c.c examples/graph_json_c.c)
target_link_libraries(plan_c PRIVATE topoplan_runtime m stdc++)
add_executable(plan_cpp examples/plan_cpp.cpp examples/graph_json_c.c)
target_link_libraries(plan_cpp PRIVATE topoplan_runtime)

# ---- tests and benchmarks ----------------------------------------------------------------------
if(TOPOPLAN_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(TOPOPLAN_FUZZ AND TOPOPLAN_BUILD_OFFLINE)
  add_subdirectory(tests/fuzz)
endif()
if(TOPOPLAN_BUILD_BENCH)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_subdirectory(tests/bench)
  endif()
endif()
