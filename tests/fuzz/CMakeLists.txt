# libFuzzer targets, one per loader (TOPOPLAN_FUZZ=ON, clang): build/bin/fuzz_<name>. The whole
# build is compiled with -fsanitize=fuzzer-no-link (coverage) besides the sanitizers of
# TOPOPLAN_SANITIZE; the targets link libFuzzer's main. tools/fuzz.sh makes the seed corpora from
# the repository's files and runs them (CI: a short run of each; a long run on demand).
function(topoplan_fuzz_target name)
  cmake_parse_arguments(PARSE_ARGV 1 fz "" "" "LIBS")
  add_executable(fuzz_${name} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_${name}.cpp)
  target_include_directories(fuzz_${name} PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(fuzz_${name} PRIVATE ${fz_LIBS})
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
endfunction()

topoplan_fuzz_target(tpw LIBS topoplan_runtime)
topoplan_fuzz_target(graph_json LIBS topoplan_data)
topoplan_fuzz_target(graph_binary LIBS topoplan_data)
topoplan_fuzz_target(safetensors LIBS topoplan_train)
topoplan_fuzz_target(floorplan_text LIBS topoplan_sim)
topoplan_fuzz_target(floorplan_png LIBS topoplan_sim)
topoplan_fuzz_target(urdf LIBS topoplan_sim)
