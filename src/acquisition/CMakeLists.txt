# Capture threads (left, right, force) on the 30 ms timer, pairing, recording, replay. QtCore only.
set(CMAKE_AUTOMOC ON)
palpation_library(acquisition DEPS palpation::hal Qt5::Core Qt5::Concurrent)
# AUTOMOC only sees headers that are sources: list the public QObject headers.
file(GLOB acquisition_qobject_headers CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/include/acquisition/*.h)
target_sources(palpation_acquisition PRIVATE ${acquisition_qobject_headers})
