# Warnings on for our own targets; call palpation_warnings(target).
function(palpation_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow=local -Wnon-virtual-dtor
                                           -Wno-deprecated-enum-enum-conversion)
  if(PALPATION_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

# Precompiled headers for targets of several sources: GoogleTest and OpenCV's core are parsed
# in every test file (about a second each on this machine), most of a small test's compile
# time. Single-file targets gain nothing (the header is compiled once either way).
# PALPATION_PCH=OFF builds without them (e.g. to check that every file includes what it uses).
option(PALPATION_PCH "Precompiled headers for the multi-file targets" ON)
# palpation_precompile(TARGET [NO_OPENCV] [headers...]): the headers, OpenCV's core (unless
# NO_OPENCV: a target that does not link it) and a few standard headers.
function(palpation_precompile target)
  cmake_parse_arguments(PP "NO_OPENCV" "" "" ${ARGN})
  get_target_property(sources ${target} SOURCES)
  list(LENGTH sources n)
  if(PALPATION_PCH AND n GREATER_EQUAL 4)
    set(headers ${PP_UNPARSED_ARGUMENTS})
    if(NOT PP_NO_OPENCV)
      list(APPEND headers <opencv2/core.hpp>)
    endif()
    target_precompile_headers(${target} PRIVATE ${headers} <algorithm> <cmath> <memory> <string> <vector>)
  endif()
endfunction()

# palpation_test(NAME SOURCES... [LIBS libs...] [LABELS labels...] [NO_OPENCV])
function(palpation_test name)
  cmake_parse_arguments(PT "NO_OPENCV" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${PT_SOURCES})
  if(PALPATION_TSAN)
    target_sources(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests/support/tsan_serial_opencv.cpp)
    target_link_libraries(${name} PRIVATE opencv_core)
  endif()
  palpation_warnings(${name})
  target_link_libraries(${name} PRIVATE ${PT_LIBS} GTest::gtest GTest::gtest_main)
  if(PT_NO_OPENCV)
    palpation_precompile(${name} NO_OPENCV <gtest/gtest.h>)
  else()
    palpation_precompile(${name} <gtest/gtest.h>)
  endif()
  target_compile_definitions(${name} PRIVATE
    PALPATION_SHARED_DATA_DIR="${PALPATION_SHARED_DATA_DIR}"
    PALPATION_SOURCE_DIR="${PALPATION_SOURCE_DIR}")
  if(NOT PT_LABELS)
    set(PT_LABELS unit)
  endif()
  gtest_discover_tests(${name} PROPERTIES LABELS "${PT_LABELS}" DISCOVERY_TIMEOUT 60)
  # `cmake --build B --target palpation_unit_tests` builds just what `ctest -L unit` runs
  # (scripts/test.sh's sanitizer pass).
  if("unit" IN_LIST PT_LABELS)
    if(NOT TARGET palpation_unit_tests)
      add_custom_target(palpation_unit_tests)
    endif()
    add_dependencies(palpation_unit_tests ${name})
  endif()
endfunction()
