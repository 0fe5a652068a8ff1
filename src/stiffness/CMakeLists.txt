# OpenCV / Eigen only: no Qt, no device headers.
find_package(nlohmann_json 3.10 REQUIRED)
palpation_library(stiffness DEPS palpation::core nlohmann_json::nlohmann_json ${OpenCV_LIBS} Eigen3::Eigen)
