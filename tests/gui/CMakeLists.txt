set(CMAKE_AUTOMOC ON)
file(GLOB gui_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(t ${gui_tests})
  get_filename_component(n ${t} NAME_WE)
  add_executable(${n} ${t})
  palpation_warnings(${n})
  target_link_libraries(${n} PRIVATE palpation_gui_lib palpation_cli_lib Qt5::Test)  # the CLI lib: tests simulate sessions in-process
  target_compile_definitions(${n} PRIVATE PALPATION_SOURCE_DIR="${PALPATION_SOURCE_DIR}"
                                          PALPATION_SHARED_DATA_DIR="${PALPATION_SHARED_DATA_DIR}")
  add_test(NAME ${n} COMMAND ${n} -platform offscreen)
  set_tests_properties(${n} PROPERTIES LABELS gui ENVIRONMENT "QT_QPA_PLATFORM=offscreen" TIMEOUT 120)
endforeach()
# The live loop test runs the 30 Hz loop in real time: alone, so parallel tests cannot starve it.
if(TEST live_loop_test)
  set_tests_properties(live_loop_test PROPERTIES RUN_SERIAL TRUE)
endif()
