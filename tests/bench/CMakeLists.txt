# Google Benchmark programs: tests/bench/<name>_bench.cpp -> build/bin/bench_<name>
function(topoplan_bench name)
  add_executable(bench_${name} ${CMAKE_CURRENT_SOURCE_DIR}/${name}_bench.cpp)
  target_include_directories(bench_${name} PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(bench_${name} PRIVATE ${ARGN} benchmark::benchmark)
endfunction()

topoplan_bench(nn topoplan_runtime)
topoplan_bench(models topoplan_runtime)
# the simulator's and the trainer's benchmarks exist only in offline builds
if(TOPOPLAN_BUILD_OFFLINE)
  topoplan_bench(sim topoplan_sim)
  topoplan_bench(train topoplan_train)
endif()
