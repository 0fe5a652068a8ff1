# Capture threads (left, right, force) on the 30 ms timer, pairing, recording, replay. QtCore only.
set(CMAKE_AUTOMOC ON)
palpation_library(acquisition DEPS palpation::hal Qt5::Core Qt5::Concurrent)
