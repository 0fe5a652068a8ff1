# app/ holds only the user-facing programs: the CLI `palpation` and the GUI `palpation-workstation`.
# Each is a library (so tests can drive it) plus a thin main.

file(GLOB cli_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cpp)
list(REMOVE_ITEM cli_srcs ${CMAKE_CURRENT_SOURCE_DIR}/cli/main.cpp)
add_library(palpation_cli_lib STATIC ${cli_srcs})
palpation_warnings(palpation_cli_lib)
target_include_directories(palpation_cli_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(palpation_cli_lib PUBLIC palpation::hal palpation::acquisition palpation::tracking
                                                palpation::stiffness palpation::surface palpation::pipeline)
target_compile_definitions(palpation_cli_lib PRIVATE PALPATION_VERSION="${PROJECT_VERSION}")
palpation_precompile(palpation_cli_lib)

add_executable(palpation cli/main.cpp)
palpation_warnings(palpation)
target_link_libraries(palpation PRIVATE palpation_cli_lib)

if(PALPATION_BUILD_GUI)
  set(CMAKE_AUTOMOC ON)
  file(GLOB gui_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/gui/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/gui/*.h)
  list(REMOVE_ITEM gui_srcs ${CMAKE_CURRENT_SOURCE_DIR}/gui/main.cpp)
  if(NOT gui_srcs)
    set(gui_srcs ${CMAKE_CURRENT_SOURCE_DIR}/gui/main.cpp)  # until the panels exist
  endif()
  add_library(palpation_gui_lib STATIC ${gui_srcs})
  palpation_warnings(palpation_gui_lib)
  target_include_directories(palpation_gui_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(palpation_gui_lib PUBLIC palpation::pipeline Qt5::Widgets Qt5::Concurrent)
  palpation_precompile(palpation_gui_lib <QtCore/QObject> <QtCore/QString> <QtGui/QImage> <QtWidgets/QWidget>)
  add_executable(palpation-workstation gui/main.cpp)
  palpation_warnings(palpation-workstation)
  target_link_libraries(palpation-workstation PRIVATE palpation_gui_lib)
endif()
