# A throw-away project that tools/cmake/dnnl.cmake configures and builds in its own cmake process
# to learn whether oneDNN is usable (header DNNL_INCLUDE_DIR, library DNNL_LIBRARY) before the real
# configure relies on it. A failure here only turns the optional backend off.
cmake_minimum_required(VERSION 3.25)
project(topoplan_probe_dnnl CXX)
add_executable(probe_dnnl probe_dnnl.cpp)
target_include_directories(probe_dnnl PRIVATE ${DNNL_INCLUDE_DIR})
target_link_libraries(probe_dnnl PRIVATE ${DNNL_LIBRARY})
