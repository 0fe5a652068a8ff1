# What both faces (the GUI and the CLI) share beyond the measurement libraries: the live
# palpation pipeline (capture pairs + force -> rectify -> track -> online presses -> map, on
# its own worker threads), the session-loading and analysis glue, the track.csv format and
# the command-line option parser. QtCore only: no widgets.
set(CMAKE_AUTOMOC ON)
palpation_library(pipeline DEPS palpation::hal palpation::acquisition palpation::tracking palpation::stiffness
                  Qt5::Core)
file(GLOB pipeline_qobject_headers CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/include/pipeline/*.h)
target_sources(palpation_pipeline PRIVATE ${pipeline_qobject_headers})
target_compile_definitions(palpation_pipeline PRIVATE PALPATION_SOURCE_DIR="${PALPATION_SOURCE_DIR}")
