# Header-only vocabulary shared by every library: Result<T>, Clock, locale-free numbers.
# No Qt, no OpenCV, no devices: tracking, stiffness and surface may depend on it.
add_library(palpation_core INTERFACE)
add_library(palpation::core ALIAS palpation_core)
target_include_directories(palpation_core INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(palpation_core INTERFACE cxx_std_17)

palpation_test(core_tests SOURCES tests/result_test.cpp tests/clock_test.cpp tests/numbers_test.cpp tests/csv_test.cpp LIBS palpation::core NO_OPENCV)
