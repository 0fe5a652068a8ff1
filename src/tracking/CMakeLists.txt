# OpenCV / Eigen only: no Qt, no device headers. yaml-cpp reads ROS camera_info files
# (calibration_ros.cpp); it is private to the library (the tests use it to write YAML).
palpation_library(tracking DEPS palpation::core ${OpenCV_LIBS} Eigen3::Eigen TEST_DEPS yaml-cpp)
target_link_libraries(palpation_tracking PRIVATE yaml-cpp)
