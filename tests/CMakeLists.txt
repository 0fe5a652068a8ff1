# Cross-library tests: integration on the simulated rig, GUI (QTest offscreen), benchmarks.
# integration/*_realdata_test.cpp read ../shared/data: their own executable, label realdata.
file(GLOB integration_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/integration/*_test.cpp)
file(GLOB integration_realdata_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/integration/*_realdata_test.cpp)
if(integration_realdata_tests)
  list(REMOVE_ITEM integration_tests ${integration_realdata_tests})
endif()
set(integration_libs palpation::hal palpation::acquisition palpation::tracking palpation::stiffness
                     palpation::surface palpation_cli_lib)
if(integration_tests)
  palpation_test(integration_tests SOURCES ${integration_tests} LIBS ${integration_libs} LABELS integration)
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
