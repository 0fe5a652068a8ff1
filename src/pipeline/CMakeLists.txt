# What both faces (the GUI and the CLI) share beyond the measurement libraries: the live
# palpation pipeline (capture pairs + force -> rectify -> track -> online presses -> map, on
# its own worker threads), the session-loading and analysis glue, the track.csv format and
# the command-line option parser. QtCore only: no widgets.
set(CMAKE_AUTOMOC ON)
palpation_library(pipeline DEPS palpation::hal palpation::acquisition palpation::tracking palpation::stiffness palpation::surface
                  Qt5::Core)
file(GLOB pipeline_qobject_headers CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/include/pipeline/*.h)
target_sources(palpation_pipeline PRIVATE ${pipeline_qobject_headers})
# Where the installed programs find their data (pipeline/data_files.h): relative to the
# executable, as GNUInstallDirs lays the install out; the source tree only for the build tree.
# Only data_files.cpp sees these paths.
file(RELATIVE_PATH palpation_data_from_bindir "${CMAKE_INSTALL_FULL_BINDIR}" "${PALPATION_INSTALL_FULL_DATADIR}")
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/data_files.cpp PROPERTIES COMPILE_DEFINITIONS
  "PALPATION_DATA_FROM_BINDIR=\"${palpation_data_from_bindir}\";PALPATION_INSTALL_DATA_DIR=\"${PALPATION_INSTALL_FULL_DATADIR}\";PALPATION_BUILD_DIR=\"${CMAKE_BINARY_DIR}\";PALPATION_SOURCE_DIR=\"${PALPATION_SOURCE_DIR}\"")
