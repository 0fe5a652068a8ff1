# OpenCV / Eigen only: no Qt, no device headers.
palpation_library(stiffness DEPS palpation::core ${OpenCV_LIBS} Eigen3::Eigen)
