# Cross-library tests: integration on the simulated rig, GUI (QTest offscreen), benchmarks.
file(GLOB integration_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/integration/*_test.cpp)
if(integration_tests)
  palpation_test(integration_tests SOURCES ${integration_tests}
                 LIBS palpation::hal palpation::acquisition palpation::tracking palpation::stiffness
                      palpation::surface palpation_cli_lib LABELS integration)
endif()
if(PALPATION_BUILD_GUI)
  add_subdirectory(gui)
endif()
if(PALPATION_BUILD_BENCH)
  add_subdirectory(bench)
endif()
