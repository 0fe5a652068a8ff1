# Devices: interfaces, the simulated rig, V4L2 and FBG interrogator backends, replay devices.
find_package(nlohmann_json 3.10 REQUIRED)
palpation_library(hal DEPS palpation::core nlohmann_json::nlohmann_json ${OpenCV_LIBS} Eigen3::Eigen PkgConfig::LIBUSB Threads::Threads)

# The simulated sm130 interrogator as a program (docs/force.md).
add_executable(palpation-sm130-sim tools/sm130_sim_main.cpp)
target_link_libraries(palpation-sm130-sim PRIVATE palpation::hal)
palpation_warnings(palpation-sm130-sim)
