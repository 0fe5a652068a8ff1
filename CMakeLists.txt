cmake_minimum_required(VERSION 3.22)
project(palpation_workstation VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(PALPATION_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(PALPATION_BUILD_GUI "Build the Qt Widgets workstation" ON)
option(PALPATION_BUILD_BENCH "Build the benchmarks under tests/bench" ON)
option(PALPATION_WERROR "Treat warnings as errors" OFF)
option(PALPATION_BUILD_FUZZ "Build the libFuzzer targets under tests/fuzz (clang only)" OFF)

include(GNUInstallDirs)
# The programs' data (the default calibration): <prefix>/share/palpation (cmake/Install.cmake).
set(PALPATION_INSTALL_DATADIR "${CMAKE_INSTALL_DATADIR}/palpation")
set(PALPATION_INSTALL_FULL_DATADIR "${CMAKE_INSTALL_FULL_DATADIR}/palpation")
include(cmake/Warnings.cmake)
include(cmake/Library.cmake)
if(PALPATION_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs videoio calib3d video)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp 0.7 REQUIRED)  # ROS camera_info files (tracking), see docs/architecture.md
find_package(Threads REQUIRED)
find_package(Qt5 5.15 REQUIRED COMPONENTS Core Concurrent Network)
if(PALPATION_BUILD_GUI)
  find_package(Qt5 5.15 REQUIRED COMPONENTS Widgets Test)
endif()
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0)
find_package(GTest REQUIRED)

enable_testing()
include(GoogleTest)

# Where tests find the real data set; tests labelled `realdata` skip with a message when absent.
set(PALPATION_SHARED_DATA_DIR "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "Folder with the real data sets")
set(PALPATION_SOURCE_DIR "${CMAKE_SOURCE_DIR}")

add_subdirectory(src/core)
add_subdirectory(src/hal)
add_subdirectory(src/acquisition)
add_subdirectory(src/tracking)
add_subdirectory(src/stiffness)
add_subdirectory(src/surface)
add_subdirectory(src/pipeline)
add_subdirectory(app)
add_subdirectory(tests)
include(cmake/Install.cmake)  # cmake --install, CPack .deb
