# Devices: interfaces, the simulated rig, V4L2 and FBG interrogator backends, replay devices.
find_package(nlohmann_json 3.10 REQUIRED)
palpation_library(hal DEPS palpation::core nlohmann_json::nlohmann_json ${OpenCV_LIBS} Eigen3::Eigen PkgConfig::LIBUSB Threads::Threads)
