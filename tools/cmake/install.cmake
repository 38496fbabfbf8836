# Install rules of the runtime (included by CMakeLists.txt): headers, libtopoplan.a and
# libtopoplan.so, the CMake package (find_package(topoplan) -> topoplan::topoplan, the shared C
# library, and topoplan::topoplan_static, the static C and C++ library) and two pkg-config files
# (topoplan.pc: the shared library, C; topoplan-static.pc: the static library, C and C++).
#   cmake --install build --prefix /opt/topoplan
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

install(TARGETS topoplan_shared topoplan_runtime EXPORT topoplanTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES ${PROJECT_SOURCE_DIR}/capi/topoplan.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/topoplan DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT topoplanTargets NAMESPACE topoplan:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/topoplan)

set(TOPOPLAN_PACKAGE_DNNL ${TOPOPLAN_HAVE_DNNL})
configure_package_config_file(${CMAKE_CURRENT_LIST_DIR}/topoplanConfig.cmake.in
  ${PROJECT_BINARY_DIR}/topoplanConfig.cmake INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/topoplan)
# before 1.0 a minor version changes the ABI: a request for 0.2 takes any 0.2.z only
if(PROJECT_VERSION_MAJOR EQUAL 0)
  set(compat SameMinorVersion)
else()
  set(compat SameMajorVersion)
endif()
write_basic_package_version_file(${PROJECT_BINARY_DIR}/topoplanConfigVersion.cmake COMPATIBILITY ${compat})
install(FILES ${PROJECT_BINARY_DIR}/topoplanConfig.cmake ${PROJECT_BINARY_DIR}/topoplanConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/topoplan)

# pkg-config: the static library's private needs are the C++ runtime, threads, libm and oneDNN
# when built with it; its C++ headers need Eigen (eigen3.pc) and the runtime's definitions
set(TOPOPLAN_PC_DEFINES "-DEIGEN_DONT_PARALLELIZE -DEIGEN_STACK_ALLOCATION_LIMIT=1048576")
set(TOPOPLAN_PC_STATIC_LIBS "-lstdc++ -lm -pthread")
if(TOPOPLAN_HAVE_DNNL)
  string(APPEND TOPOPLAN_PC_DEFINES " -DTOPOPLAN_HAVE_DNNL=1")
  string(PREPEND TOPOPLAN_PC_STATIC_LIBS "-ldnnl ")
endif()
# relocatable: the prefix is found from where the .pc file lies (pkg-config's ${pcfiledir}), so
# `cmake --install build --prefix DIR` works for any DIR
file(RELATIVE_PATH TOPOPLAN_PC_UP "/p/${CMAKE_INSTALL_LIBDIR}/pkgconfig" "/p")
foreach(pc topoplan topoplan-static)
  configure_file(${CMAKE_CURRENT_LIST_DIR}/${pc}.pc.in ${PROJECT_BINARY_DIR}/${pc}.pc @ONLY)
  install(FILES ${PROJECT_BINARY_DIR}/${pc}.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
endforeach()
