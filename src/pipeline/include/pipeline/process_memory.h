#pragma once
// Resident memory of this process (Linux /proc/self/statm), for the "memory stays flat over a
// long run" figures of --print-stats and the benchmarks.

namespace palpation::pipeline {

// Resident set size in MiB; NaN when /proc is not readable.
double resident_memory_mb();

}  // namespace palpation::pipeline
