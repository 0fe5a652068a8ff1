# Capture threads (left, right, force) on the 30 ms timer, pairing, recording, replay. QtCore only.
set(CMAKE_AUTOMOC ON)
palpation_library(acquisition DEPS palpation::hal Qt5::Core Qt5::Concurrent)
# AUTOMOC only sees headers that are sources: list the public QObject headers.
file(GLOB acquisition_qobject_headers CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/include/acquisition/*.h)
target_sources(palpation_acquisition PRIVATE ${acquisition_qobject_headers})
# A small headless tool that prints what capture achieves on the simulated rig (not a test).
add_executable(capture_timing tools/capture_timing.cpp)
palpation_warnings(capture_timing)
target_link_libraries(capture_timing PRIVATE palpation::acquisition)
