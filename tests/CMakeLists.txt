find_package(GTest REQUIRED)
include(GoogleTest)

# one GoogleTest executable per module: tests/<module>/*_test.cpp -> build/bin/test_<module>
function(topoplan_test_suite module)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*_test.cpp
                                      ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*_test.c)
  if(NOT sources)
    return()
  endif()
  file(GLOB helpers CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*_helpers.cpp
                                      ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*_helpers.c)
  # every suite counts heap allocations (tests/common/alloc_counter.h)
  add_executable(test_${module} ${sources} ${helpers} ${CMAKE_CURRENT_SOURCE_DIR}/common/alloc_counter.cpp)
  target_include_directories(test_${module} PRIVATE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/tools
                                                    ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(test_${module} PRIVATE ${ARGN} GTest::gtest GTest::gtest_main)
  target_compile_definitions(test_${module} PRIVATE
    TOPOPLAN_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
    TOPOPLAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    TOPOPLAN_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  gtest_discover_tests(test_${module} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${module})
endfunction()

topoplan_test_suite(core topoplan_runtime)
topoplan_test_suite(nn topoplan_runtime)
topoplan_test_suite(models topoplan_runtime)
topoplan_test_suite(map topoplan_runtime)
topoplan_test_suite(nav topoplan_runtime)
# the navigator's tests also drive the simulator's robot when the simulator is built
if(TARGET test_nav AND TARGET topoplan_sim)
  target_link_libraries(test_nav PRIVATE topoplan_sim)
  target_compile_definitions(test_nav PRIVATE TOPOPLAN_NAV_WITH_SIM=1)
endif()
topoplan_test_suite(capi topoplan_runtime)
if(TARGET topoplan_data)
  topoplan_test_suite(dataio topoplan_data)
endif()
if(TARGET topoplan_sim)
  topoplan_test_suite(sim topoplan_sim)
endif()
if(TARGET topoplan_viz)
  topoplan_test_suite(viz topoplan_viz)
endif()
if(TARGET topoplan_train)
  topoplan_test_suite(train topoplan_train)
endif()
# end-to-end tests of the command line need the topoplan binary (offline builds only)
if(TARGET topoplan AND TARGET topoplan_data)
  topoplan_test_suite(cli topoplan_data)
  add_dependencies(test_cli topoplan plan_c plan_cpp)
endif()
