# Devices: interfaces, the simulated rig, V4L2 and FBG interrogator backends, replay devices.
palpation_library(hal DEPS palpation::core ${OpenCV_LIBS} Eigen3::Eigen PkgConfig::LIBUSB Threads::Threads)
