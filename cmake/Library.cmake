# palpation_library(NAME DEPS... ) for the library in the current folder:
#   include/  public headers, src/*.cpp sources (globbed, so adding a file needs no edit here),
#   tests/*_test.cpp unit tests (one executable, label `unit`),
#   tests/*_realdata_test.cpp tests on ../shared/data (label `realdata`).
function(palpation_library name)
  cmake_parse_arguments(PL "" "" "DEPS;TEST_DEPS" ${ARGN})
  file(GLOB_RECURSE srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
  if(srcs)
    add_library(palpation_${name} STATIC ${srcs})
    palpation_warnings(palpation_${name})
    target_include_directories(palpation_${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                                 PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
    target_link_libraries(palpation_${name} PUBLIC ${PL_DEPS})
    set_target_properties(palpation_${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
    palpation_precompile(palpation_${name})
  else()
    add_library(palpation_${name} INTERFACE)
    target_include_directories(palpation_${name} INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
    target_link_libraries(palpation_${name} INTERFACE ${PL_DEPS})
  endif()
  add_library(palpation::${name} ALIAS palpation_${name})

  file(GLOB unit_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/*_test.cpp)
  file(GLOB real_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/*_realdata_test.cpp)
  if(real_tests)
    list(REMOVE_ITEM unit_tests ${real_tests})
  endif()
  if(unit_tests)
    palpation_test(${name}_tests SOURCES ${unit_tests} LIBS palpation::${name} ${PL_TEST_DEPS} LABELS unit)
  endif()
  if(real_tests)
    palpation_test(${name}_realdata_tests SOURCES ${real_tests} LIBS palpation::${name} ${PL_TEST_DEPS} LABELS realdata)
  endif()
endfunction()
