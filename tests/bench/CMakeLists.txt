# Benchmarks print their figures; they are built with the tests but not run by ctest.
# Each bench_*.cpp is one executable; run them with scripts/bench.sh.
# (bench_sm130: sm130 decode throughput and server-to-application latency at 1 kHz, docs/force.md.)
# (bench_v4l2: the V4L2 backend through the emulator at 30 and 60 Hz, docs/acquisition.md.)
find_package(benchmark QUIET)
file(GLOB benches CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(b ${benches})
  get_filename_component(n ${b} NAME_WE)
  add_executable(${n} ${b})
  palpation_warnings(${n})
  target_link_libraries(${n} PRIVATE palpation::hal palpation::tracking palpation::stiffness palpation::surface)
  if(benchmark_FOUND)
    target_link_libraries(${n} PRIVATE benchmark::benchmark)
  endif()
  target_compile_definitions(${n} PRIVATE PALPATION_SHARED_DATA_DIR="${PALPATION_SHARED_DATA_DIR}"
                                          PALPATION_SOURCE_DIR="${PALPATION_SOURCE_DIR}")
endforeach()

# bench_tracking compares against OpenCV's own trackers (contrib `tracking` module:
# TrackerKCF, TrackerCSRT, legacy MOSSE) when the module is installed.
if(TARGET bench_tracking)
  find_package(OpenCV QUIET COMPONENTS tracking)
  if(OpenCV_FOUND AND TARGET opencv_tracking)
    target_link_libraries(bench_tracking PRIVATE opencv_tracking)
    target_compile_definitions(bench_tracking PRIVATE PALPATION_HAVE_OPENCV_TRACKING=1)
  endif()
endif()

# bench_live runs the capture session and the live pipeline (QtCore).
if(TARGET bench_live)
  target_link_libraries(bench_live PRIVATE palpation::pipeline palpation::acquisition)
endif()

# bench_session records and replays through the acquisition recorder/player and the live pipeline.
if(TARGET bench_session)
  target_link_libraries(bench_session PRIVATE palpation::pipeline palpation::acquisition)
endif()

# bench_stiffness joins 30 Hz track rows to the force as the live pipeline does.
if(TARGET bench_stiffness)
  target_link_libraries(bench_stiffness PRIVATE palpation::pipeline)
endif()

# bench_surface puts cv::TrackerCSRT beside the surface tracker when the contrib module exists.
if(TARGET bench_surface)
  find_package(OpenCV QUIET COMPONENTS tracking)
  if(OpenCV_FOUND AND TARGET opencv_tracking)
    target_link_libraries(bench_surface PRIVATE opencv_tracking)
    target_compile_definitions(bench_surface PRIVATE PALPATION_HAVE_OPENCV_TRACKING=1)
  endif()
endif()

# bench_v4l2 runs the V4L2 backend over the emulator inside a capture session (QtCore).
if(TARGET bench_v4l2)
  target_link_libraries(bench_v4l2 PRIVATE palpation::acquisition)
endif()
