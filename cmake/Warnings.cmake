# Warnings on for our own targets; call palpation_warnings(target).
function(palpation_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow=local -Wnon-virtual-dtor
                                           -Wno-deprecated-enum-enum-conversion)
  if(PALPATION_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

# palpation_test(NAME SOURCES... [LIBS libs...] [LABELS labels...])
function(palpation_test name)
  cmake_parse_arguments(PT "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${PT_SOURCES})
  if(PALPATION_TSAN)
    target_sources(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests/support/tsan_serial_opencv.cpp)
    target_link_libraries(${name} PRIVATE opencv_core)
  endif()
  palpation_warnings(${name})
  target_link_libraries(${name} PRIVATE ${PT_LIBS} GTest::gtest GTest::gtest_main)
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
