# oneDNN, the optional host GEMM backend, probed before it is used so that a broken or partial
# install turns the backend off with one line instead of stopping the configure.
#
# The runtime calls oneDNN's CPU engine through its C API only, so it needs libdnnl and its
# header, nothing else. Debian's package config (dnnl-config.cmake) is not used: it calls
# find_package(OpenCL REQUIRED) because Debian builds oneDNN with the OpenCL GPU runtime, which
# would make OpenCL's development files (a mere Recommends of libdnnl-dev) a build dependency.
# The library and header are tried in a throw-away project (tools/cmake/probe_dnnl, in its own
# cmake process) that must configure, compile and link.
# Sets TOPOPLAN_HAVE_DNNL, TOPOPLAN_DNNL_HOW (one line for the configure summary) and, when on,
# the imported target DNNL::dnnl.

set(TOPOPLAN_HAVE_DNNL OFF)
set(TOPOPLAN_DNNL_HOW "off (TOPOPLAN_WITH_DNNL=OFF)")
if(TOPOPLAN_WITH_DNNL)
  find_library(DNNL_LIBRARY NAMES dnnl)
  find_path(DNNL_INCLUDE_DIR NAMES oneapi/dnnl/dnnl.h)
  if(NOT DNNL_LIBRARY OR NOT DNNL_INCLUDE_DIR)
    set(TOPOPLAN_DNNL_HOW "off, Eigen only: no libdnnl or no oneapi/dnnl/dnnl.h (Debian: libdnnl-dev)")
  else()
    set(dir ${CMAKE_BINARY_DIR}/probe_dnnl)
    file(REMOVE_RECURSE ${dir})
    # a separate cmake process, so that a failure there cannot fail this configure
    execute_process(
      COMMAND ${CMAKE_COMMAND} -S ${CMAKE_CURRENT_LIST_DIR}/probe_dnnl -B ${dir} -G ${CMAKE_GENERATOR}
              -DCMAKE_CXX_COMPILER=${CMAKE_CXX_COMPILER}
              -DDNNL_LIBRARY=${DNNL_LIBRARY} -DDNNL_INCLUDE_DIR=${DNNL_INCLUDE_DIR}
      RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
    if(rc EQUAL 0)
      execute_process(COMMAND ${CMAKE_COMMAND} --build ${dir} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
    endif()
    if(rc EQUAL 0)
      add_library(DNNL::dnnl UNKNOWN IMPORTED)
      set_target_properties(DNNL::dnnl PROPERTIES IMPORTED_LOCATION ${DNNL_LIBRARY}
        INTERFACE_INCLUDE_DIRECTORIES ${DNNL_INCLUDE_DIR})
      set(TOPOPLAN_HAVE_DNNL ON)
      set(TOPOPLAN_DNNL_HOW "on (${DNNL_LIBRARY})")
    else()
      # the first line that says what went wrong
      set(why "")
      foreach(pattern "fatal error[^\n]*" "undefined reference[^\n]*" "cannot find[^\n]*" "CMake Error[^\n]*")
        if(NOT why)
          string(REGEX MATCH "${pattern}" why "${out}")
        endif()
      endforeach()
      if(NOT why)
        set(why "see ${dir}")
      endif()
      set(TOPOPLAN_DNNL_HOW "off, Eigen only: ${DNNL_LIBRARY} does not link a test program (${why})")
    endif()
  endif()
endif()
