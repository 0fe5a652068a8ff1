# Cross-library tests: integration on the simulated rig, GUI (QTest offscreen), benchmarks.
# integration/*_realdata_test.cpp read ../shared/data: their own executable, label realdata.
file(GLOB integration_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/integration/*_test.cpp)
file(GLOB integration_realdata_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/integration/*_realdata_test.cpp)
if(integration_realdata_tests)
  list(REMOVE_ITEM integration_tests ${integration_realdata_tests})
endif()
# integration/live_*_test.cpp run the live loop in real time against the truth: their own
# executable, run alone (RUN_SERIAL), so a parallel test cannot starve the 30 Hz loop.
file(GLOB integration_live_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/integration/live_*_test.cpp)
if(integration_live_tests)
  list(REMOVE_ITEM integration_tests ${integration_live_tests})
endif()
set(integration_libs palpation::hal palpation::acquisition palpation::tracking palpation::stiffness
                     palpation::surface palpation_cli_lib)
if(integration_tests)
  palpation_test(integration_tests SOURCES ${integration_tests} LIBS ${integration_libs} LABELS integration)
endif()
if(integration_live_tests)
  add_executable(integration_live_tests ${integration_live_tests})
  palpation_warnings(integration_live_tests)
  palpation_precompile(integration_live_tests <gtest/gtest.h>)
  target_link_libraries(integration_live_tests PRIVATE ${integration_libs} GTest::gtest GTest::gtest_main)
  target_compile_definitions(integration_live_tests PRIVATE PALPATION_SHARED_DATA_DIR="${PALPATION_SHARED_DATA_DIR}"
                                                             PALPATION_SOURCE_DIR="${PALPATION_SOURCE_DIR}")
  # The record-kill test runs the real `palpation` binary as a child process.
  add_dependencies(integration_live_tests palpation)
  target_compile_definitions(integration_live_tests PRIVATE PALPATION_CLI="$<TARGET_FILE:palpation>")
  gtest_discover_tests(integration_live_tests PROPERTIES LABELS integration RUN_SERIAL TRUE DISCOVERY_TIMEOUT 60)
endif()
if(integration_realdata_tests)
  palpation_test(integration_realdata_tests SOURCES ${integration_realdata_tests} LIBS ${integration_libs}
                 LABELS realdata)
endif()
if(PALPATION_BUILD_GUI)
  add_subdirectory(gui)
endif()
if(PALPATION_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(PALPATION_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()
