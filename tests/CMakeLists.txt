if(CMAKE_CROSSCOMPILING)
  # the host's libgtest is built for the host: build Debian's GoogleTest sources for the target
  set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
  set(BUILD_GMOCK OFF CACHE BOOL "" FORCE)
  add_subdirectory(/usr/src/googletest ${CMAKE_BINARY_DIR}/googletest EXCLUDE_FROM_ALL)
  if(NOT TARGET GTest::gtest_main)  # GoogleTest >= 1.11 defines these itself
    add_library(GTest::gtest ALIAS gtest)
    add_library(GTest::gtest_main ALIAS gtest_main)
  endif()
else()
  find_package(GTest REQUIRED)
endif()
include(GoogleTest)

# one GoogleTest executable per module: topoplan_test_suite(<module> SOURCES <files in tests/<module>>
# LIBS <libraries>) -> build/bin/test_<module>; every suite counts heap allocations
# (tests/common/alloc_counter.h)
function(topoplan_test_suite module)
  cmake_parse_arguments(PARSE_ARGV 1 suite "" "" "SOURCES;LIBS")
  list(TRANSFORM suite_SOURCES PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/${module}/)
  add_executable(test_${module} ${suite_SOURCES} ${CMAKE_CURRENT_SOURCE_DIR}/common/alloc_counter.cpp)
  target_include_directories(test_${module} PRIVATE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/tools
                                                    ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(test_${module} PRIVATE ${suite_LIBS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(test_${module} PRIVATE
    TOPOPLAN_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
    TOPOPLAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    TOPOPLAN_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  # each build tree's tests write their scratch files under it (GoogleTest's TempDir() reads
  # TEST_TMPDIR), so two checkouts testing at once never share a file in /tmp; a GTEST_SKIP is
  # reported by ctest as skipped, not counted as passed
  set(scratch ${CMAKE_BINARY_DIR}/test-tmp/${module})
  file(MAKE_DIRECTORY ${scratch})
  gtest_discover_tests(test_${module} DISCOVERY_TIMEOUT 60
                       PROPERTIES LABELS ${module} ENVIRONMENT "TEST_TMPDIR=${scratch}/"
                                  SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
endfunction()

topoplan_test_suite(core LIBS topoplan_runtime
  SOURCES arena_test.cpp file_io_test.cpp rng_test.cpp tpw_test.cpp worker_pool_test.cpp)
topoplan_test_suite(nn LIBS topoplan_runtime
  SOURCES fixed_point_test.cpp gemm_test.cpp kernels_test.cpp)
topoplan_test_suite(models LIBS topoplan_runtime
  SOURCES golden_test.cpp link_classifier_test.cpp model_init_test.cpp model_spec_test.cpp model_tables_test.cpp planner_gnn_test.cpp policy_test.cpp)
topoplan_test_suite(map LIBS topoplan_runtime
  SOURCES edge_calibration_test.cpp symbolic_planners_test.cpp topo_map_test.cpp)
topoplan_test_suite(nav LIBS topoplan_runtime
  SOURCES navigator_test.cpp plan_test.cpp)
# the navigator's tests also drive the simulator's robot when the simulator is built
if(TOPOPLAN_BUILD_OFFLINE)
  target_link_libraries(test_nav PRIVATE topoplan_sim)
  target_compile_definitions(test_nav PRIVATE TOPOPLAN_NAV_WITH_SIM=1)
endif()
topoplan_test_suite(capi LIBS topoplan_runtime
  SOURCES capi_c_helpers.c capi_contract_test.cpp capi_test.cpp capi_threads_test.cpp)
# the offline side: file formats, simulator, pictures, trainer and the command line end to end
if(TOPOPLAN_BUILD_OFFLINE)
  topoplan_test_suite(dataio LIBS topoplan_data
    SOURCES directories_test.cpp exploration_set_test.cpp graph_test.cpp safetensors_test.cpp)
  topoplan_test_suite(sim LIBS topoplan_sim
    SOURCES agents_test.cpp apartment_test.cpp detmath_test.cpp edge_noise_test.cpp env_test.cpp
            exploration_data_test.cpp exploration_dataset_test.cpp exploration_eval_test.cpp explore_test.cpp
            floorplan_test.cpp ground_truth_test.cpp nav_episode_test.cpp nav_world_test.cpp png_io_test.cpp
            png_test_helpers.cpp renderer_test.cpp robot_test.cpp world_test.cpp)
  target_link_libraries(test_sim PRIVATE PNG::PNG)  # the tests write their PNG fixtures
  topoplan_test_suite(viz LIBS topoplan_viz
    SOURCES draw_test.cpp episode_draw_test.cpp plan_draw_test.cpp plot_test.cpp)
  # the runner of the command-line tests (tests/cli/cli_helpers.h), shared by every suite that
  # runs build/bin/topoplan; TOPOPLAN_TEST_BIN_DIR in the environment points it at another build
  add_library(topoplan_test_cli STATIC cli/cli_helpers.cpp)
  target_link_libraries(topoplan_test_cli PUBLIC GTest::gtest)
  target_compile_definitions(topoplan_test_cli PRIVATE
    TOPOPLAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}" TOPOPLAN_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  topoplan_test_suite(train LIBS topoplan_train topoplan_test_cli
    SOURCES autograd_test.cpp checkpoint_io_test.cpp edge_calibration_fit_test.cpp learned_graphs_test.cpp link_parity_test.cpp link_trainer_test.cpp optim_test.cpp planner_graph_set_test.cpp planner_metrics_test.cpp planner_parity_test.cpp planner_quantize_test.cpp planner_train_test.cpp planner_trainer_test.cpp planner_warm_start_test.cpp synthetic_graphs_test.cpp train_cli_test.cpp)
  add_dependencies(test_train topoplan)
  topoplan_test_suite(rl LIBS topoplan_rl topoplan_test_cli
    SOURCES conv2d_rows_test.cpp conv_quantize_test.cpp policy_parity_test.cpp ppo_golden_test.cpp ppo_rollout_test.cpp ppo_trainer_test.cpp train_policy_cli_test.cpp)
  add_dependencies(test_rl topoplan)
  topoplan_test_suite(cli LIBS topoplan_train topoplan_test_cli
    SOURCES bad_input_cli_test.cpp demo_cli_test.cpp eval_nav_cli_test.cpp examples_cli_test.cpp link_data_cli_test.cpp
            mpi_cli_test.cpp plan_cli_test.cpp planner_variant_cli_test.cpp planning_consistency_test.cpp quantize_cli_test.cpp train_faults_cli_test.cpp weights_cli_test.cpp)
  add_dependencies(test_cli topoplan plan_c plan_cpp)
  # the MPI layer (src/dist): the ordered sum on one process here, and on 2 and 3 ranks under
  # mpiexec below; the CLI tests run mpiexec themselves (skipped, saying why, without MPI)
  topoplan_test_suite(dist LIBS topoplan_dist SOURCES ordered_sum_test.cpp)
  if(TOPOPLAN_HAVE_MPI)
    target_compile_definitions(topoplan_test_cli PRIVATE TOPOPLAN_MPIEXEC="${MPIEXEC_EXECUTABLE}")
    target_compile_definitions(test_cli PRIVATE TOPOPLAN_MPIEXEC="${MPIEXEC_EXECUTABLE}")
    foreach(ranks 2 3)
      add_test(NAME Dist.OrderedSumOn${ranks}Ranks
               COMMAND ${MPIEXEC_EXECUTABLE} -np ${ranks} --oversubscribe $<TARGET_FILE:test_dist>)
      set_tests_properties(Dist.OrderedSumOn${ranks}Ranks PROPERTIES LABELS dist TIMEOUT 120
        ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1")
    endforeach()
  endif()
endif()
# the set-up: the dependency check fails when the install list lacks a package the build uses
add_test(NAME Setup.DependencyCheckFailsWithoutAListedPackage
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/setup/check_deps_test.sh ${CMAKE_BINARY_DIR})
set_tests_properties(Setup.DependencyCheckFailsWithoutAListedPackage PROPERTIES LABELS setup)
