# The examples as a project of their own, built against an installed topoplan: what a user's
# project does (README "Using the library"). tools/check-install.sh builds it in CI.
#   cmake -S examples -B build-examples -DCMAKE_PREFIX_PATH=/opt/topoplan && cmake --build build-examples
# plan_c links the shared library (the C API), plan_cpp the static one (the C++ runtime).
cmake_minimum_required(VERSION 3.16)
project(topoplan_examples LANGUAGES C CXX)
set(CMAKE_C_STANDARD 99)
set(CMAKE_CXX_STANDARD 17)

find_package(topoplan 0.2 REQUIRED)

add_executable(plan_c plan_c.c graph_json_c.c)
target_link_libraries(plan_c PRIVATE topoplan::topoplan m)
add_executable(plan_cpp plan_cpp.cpp graph_json_c.c)
target_link_libraries(plan_cpp PRIVATE topoplan::topoplan_static)
