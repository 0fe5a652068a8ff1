# libFuzzer targets for the session parsers (PALPATION_BUILD_FUZZ=ON, clang only):
#   fuzz_session_json  session.json (json::parse, metadata_from_json, to_json)
#   fuzz_force_csv     force.csv / frames.csv (whole file and single rows)
#   fuzz_ros_camera_info  ROS camera_info YAML (tracking::parse_ros_camera_info, yaml-cpp)
#   fuzz_sm130         sm130 interrogator replies (hal/sm130_protocol.h: framing, #GET_DATA decoder);
#                      corpus replayed in hal_tests (Sm130FuzzCorpus.*)
#   fuzz_imon          I-MON USB spectrometer replies (hal/imon_protocol.h decoder and parsers,
#                      hal/imon_peaks.h peak fit); corpus replayed in hal_tests (ImonFuzzCorpus.*)
# The parsers (json.cpp, session_format.cpp) are compiled again here with coverage
# instrumentation; the seed corpora are in corpus/. The normal build runs every corpus file
# through the same entry functions (fuzz_entries.h) in hal_tests (SessionFuzzCorpus.*), and
# corpus/ros_camera_info through fuzz_calibration_entry.h in tracking_tests (CalibrationFuzzCorpus.*).
# scripts/test.sh builds only these targets (build-fuzz/) and runs each for a bounded time.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(WARNING "PALPATION_BUILD_FUZZ=ON needs clang (libFuzzer); the fuzz targets are not built with "
                  "${CMAKE_CXX_COMPILER_ID}. Configure with CC=clang CXX=clang++.")
  return()
endif()

# (palpation_warnings has GCC-only options; clang gets its own set here.)
set(palpation_fuzz_warnings -Wall -Wextra -Wpedantic -Wshadow)
set(palpation_fuzz_sanitizers -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
add_library(palpation_fuzz_session STATIC
  ${PALPATION_SOURCE_DIR}/src/hal/src/session/json.cpp
  ${PALPATION_SOURCE_DIR}/src/hal/src/session/session_format.cpp)
target_include_directories(palpation_fuzz_session PUBLIC ${PALPATION_SOURCE_DIR}/src/hal/include)
target_link_libraries(palpation_fuzz_session PUBLIC palpation::core opencv_core)
target_compile_options(palpation_fuzz_session PUBLIC -fsanitize=fuzzer-no-link ${palpation_fuzz_sanitizers} -g)
target_compile_options(palpation_fuzz_session PRIVATE ${palpation_fuzz_warnings})

foreach(target fuzz_session_json fuzz_force_csv)
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE palpation_fuzz_session)
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer ${palpation_fuzz_sanitizers} ${palpation_fuzz_warnings})
  target_link_options(${target} PRIVATE -fsanitize=fuzzer ${palpation_fuzz_sanitizers})
endforeach()

# The camera_info reader: calibration_ros.cpp instrumented; yaml-cpp is Debian's shared
# library (not instrumented: the fuzzer is guided by our code's coverage, ASan/UBSan still
# watch every call into it).
add_library(palpation_fuzz_calibration STATIC ${PALPATION_SOURCE_DIR}/src/tracking/src/calibration_ros.cpp)
target_include_directories(palpation_fuzz_calibration PUBLIC ${PALPATION_SOURCE_DIR}/src/tracking/include)
target_link_libraries(palpation_fuzz_calibration PUBLIC palpation::core opencv_core PRIVATE yaml-cpp)
target_compile_options(palpation_fuzz_calibration PUBLIC -fsanitize=fuzzer-no-link ${palpation_fuzz_sanitizers} -g)
target_compile_options(palpation_fuzz_calibration PRIVATE ${palpation_fuzz_warnings})
add_executable(fuzz_ros_camera_info fuzz_ros_camera_info.cpp)
target_link_libraries(fuzz_ros_camera_info PRIVATE palpation_fuzz_calibration)
target_compile_options(fuzz_ros_camera_info PRIVATE -fsanitize=fuzzer ${palpation_fuzz_sanitizers} ${palpation_fuzz_warnings})
target_link_options(fuzz_ros_camera_info PRIVATE -fsanitize=fuzzer ${palpation_fuzz_sanitizers})

# The sm130 reply framing and decoder (pure, no dependencies beyond core).
add_library(palpation_fuzz_sm130 STATIC ${PALPATION_SOURCE_DIR}/src/hal/src/sm130_protocol.cpp)
target_include_directories(palpation_fuzz_sm130 PUBLIC ${PALPATION_SOURCE_DIR}/src/hal/include)
target_link_libraries(palpation_fuzz_sm130 PUBLIC palpation::core)
target_compile_options(palpation_fuzz_sm130 PUBLIC -fsanitize=fuzzer-no-link ${palpation_fuzz_sanitizers} -g)
target_compile_options(palpation_fuzz_sm130 PRIVATE ${palpation_fuzz_warnings})
add_executable(fuzz_sm130 fuzz_sm130.cpp)
target_link_libraries(fuzz_sm130 PRIVATE palpation_fuzz_sm130)
target_compile_options(fuzz_sm130 PRIVATE -fsanitize=fuzzer ${palpation_fuzz_sanitizers} ${palpation_fuzz_warnings})
target_link_options(fuzz_sm130 PRIVATE -fsanitize=fuzzer ${palpation_fuzz_sanitizers})

# The I-MON reply decoder, answer parsers and FBG peak fit (pure, no dependencies beyond core).
add_library(palpation_fuzz_imon STATIC ${PALPATION_SOURCE_DIR}/src/hal/src/imon_protocol.cpp
                                       ${PALPATION_SOURCE_DIR}/src/hal/src/imon_peaks.cpp)
target_include_directories(palpation_fuzz_imon PUBLIC ${PALPATION_SOURCE_DIR}/src/hal/include)
target_link_libraries(palpation_fuzz_imon PUBLIC palpation::core)
target_compile_options(palpation_fuzz_imon PUBLIC -fsanitize=fuzzer-no-link ${palpation_fuzz_sanitizers} -g)
target_compile_options(palpation_fuzz_imon PRIVATE ${palpation_fuzz_warnings})
add_executable(fuzz_imon fuzz_imon.cpp)
target_link_libraries(fuzz_imon PRIVATE palpation_fuzz_imon)
target_compile_options(fuzz_imon PRIVATE -fsanitize=fuzzer ${palpation_fuzz_sanitizers} ${palpation_fuzz_warnings})
target_link_options(fuzz_imon PRIVATE -fsanitize=fuzzer ${palpation_fuzz_sanitizers})
