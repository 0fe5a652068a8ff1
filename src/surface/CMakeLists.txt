# OpenCV / Eigen only: no Qt, no device headers. Reuses the tracking library's template
# update (log_polar.h), matching (gradient_ncc.h) and alignment (template_alignment.h).
palpation_library(surface DEPS palpation::core palpation::tracking ${OpenCV_LIBS} Eigen3::Eigen)
