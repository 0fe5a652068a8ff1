// Linked into the test programs of a ThreadSanitizer build only (cmake/Warnings.cmake):
// OpenCV's parallel_for_ pool (TBB here) is not instrumented, so ThreadSanitizer cannot see
// its hand-overs and would report every parallel loop body as a race. With one OpenCV thread
// the loops run in the calling thread; our own threads (capture, pipeline, surface worker)
// are what the run checks. Serial and parallel runs give the same numbers (tested).
#include <opencv2/core/utility.hpp>

namespace {
const bool opencv_serial = [] {
  cv::setNumThreads(1);
  return true;
}();
}  // namespace
