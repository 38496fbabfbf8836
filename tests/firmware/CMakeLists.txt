# The firmware test (tools/check-cortexm.sh runs it): the runtime built from the one source list
# (tools/cmake/runtime_sources.cmake) and planner_firmware.c with an int8 planner, link classifier
# and policy as constant arrays, for the host (the reference) and, with tools/cmake/arm-none-eabi.cmake, for Cortex-M4
# bare metal under QEMU (TOPOPLAN_BARE_METAL: no threads, files, exceptions or RTTI); with
# tools/cmake/aarch64-linux-gnu.cmake, for aarch64 Linux under qemu-user (the NEON paths).
#   cmake -S tests/firmware -B build-cortexm --toolchain $PWD/tools/cmake/arm-none-eabi.cmake \
#         -DTOPOPLAN_FIRMWARE_WEIGHTS=planner_int8.tpw -DTOPOPLAN_FIRMWARE_LINK_WEIGHTS=link_int8.tpw \
#         -DTOPOPLAN_FIRMWARE_POLICY_WEIGHTS=policy_int8.tpw
cmake_minimum_required(VERSION 3.25)
project(topoplan_firmware LANGUAGES C CXX)
set(TOPOPLAN_FIRMWARE_WEIGHTS "" CACHE FILEPATH "the .tpw the program plans with (a quantized planner)")
set(TOPOPLAN_FIRMWARE_LINK_WEIGHTS "" CACHE FILEPATH "the link classifier it encodes with (quantized)")
set(TOPOPLAN_FIRMWARE_POLICY_WEIGHTS "" CACHE FILEPATH "the policy it steps (quantized)")
set(firmware_planner ${TOPOPLAN_FIRMWARE_WEIGHTS})
set(firmware_link ${TOPOPLAN_FIRMWARE_LINK_WEIGHTS})
set(firmware_policy ${TOPOPLAN_FIRMWARE_POLICY_WEIGHTS})
foreach(model planner link policy)
  if(NOT EXISTS "${firmware_${model}}")
    message(FATAL_ERROR "the ${model} weights '${firmware_${model}}' are not a file (topoplan quantize writes them; "
                        "TOPOPLAN_FIRMWARE_WEIGHTS, _LINK_WEIGHTS, _POLICY_WEIGHTS)")
  endif()
endforeach()
get_filename_component(root ${CMAKE_CURRENT_SOURCE_DIR}/../.. ABSOLUTE)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_C_STANDARD 99)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O2 -DNDEBUG")
set(CMAKE_C_FLAGS_RELEASE "-O2 -DNDEBUG")
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
# bare metal: the Cortex-M toolchain (no operating system); a cross build for aarch64 Linux
# (tools/cmake/aarch64-linux-gnu.cmake) is a hosted build like the native one
if(CMAKE_SYSTEM_NAME STREQUAL "Generic")
  set(bare_metal TRUE)
else()
  set(bare_metal FALSE)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
include(${root}/tools/cmake/runtime_sources.cmake)
set(sources ${TOPOPLAN_RUNTIME_SOURCES})
if(NOT bare_metal)
  list(APPEND sources ${TOPOPLAN_RUNTIME_FILE_SOURCES})
endif()
list(TRANSFORM sources PREPEND ${root}/)
set(no_contract ${TOPOPLAN_RUNTIME_NO_CONTRACT_SOURCES})
list(TRANSFORM no_contract PREPEND ${root}/)
set_source_files_properties(${no_contract} PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
add_library(topoplan_firmware_runtime STATIC ${sources})
target_include_directories(topoplan_firmware_runtime PUBLIC ${root}/include ${root}/capi PRIVATE ${root}/src)
target_compile_definitions(topoplan_firmware_runtime PUBLIC EIGEN_DONT_PARALLELIZE)
target_link_libraries(topoplan_firmware_runtime PUBLIC Eigen3::Eigen)
target_compile_options(topoplan_firmware_runtime PRIVATE -Wall -Wextra)
if(bare_metal)
  target_compile_definitions(topoplan_firmware_runtime PUBLIC TOPOPLAN_BARE_METAL EIGEN_NO_IO)
else()
  find_package(Threads REQUIRED)
  target_link_libraries(topoplan_firmware_runtime PUBLIC Threads::Threads)
endif()

# the weights as 64-byte aligned constant arrays (the C API loads from them without a copy)
set(weights_c)
foreach(model planner link policy)
  set(out ${CMAKE_BINARY_DIR}/firmware_${model}_weights.c)
  add_custom_command(OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} -DIN=${firmware_${model}} -DOUT=${out} -DNAME=topoplan_firmware_${model}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
    DEPENDS ${firmware_${model}} ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
    COMMENT "embedding ${firmware_${model}}")
  list(APPEND weights_c ${out})
endforeach()
add_executable(planner_firmware planner_firmware.c alloc_count.c ${weights_c})
target_link_libraries(planner_firmware PRIVATE topoplan_firmware_runtime)
if(bare_metal)
  set_target_properties(planner_firmware PROPERTIES SUFFIX .elf LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/mps2_an386.ld)
  target_sources(planner_firmware PRIVATE startup_mps2.c)
  target_compile_definitions(planner_firmware PRIVATE TOPOPLAN_COUNT_ALLOCATIONS)
  target_link_options(planner_firmware PRIVATE -T${CMAKE_CURRENT_SOURCE_DIR}/mps2_an386.ld
    -Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc,--wrap=memalign -Wl,-Map=${CMAKE_BINARY_DIR}/planner_firmware.map)
  # the C++ runtime's libraries (the C program does not pull them in itself)
  target_link_libraries(planner_firmware PRIVATE stdc++ m)
endif()
