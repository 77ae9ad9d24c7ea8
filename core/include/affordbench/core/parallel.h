// A worker pool for independent items (trials): dynamic assignment, first error wins.
#pragma once

#include <cstddef>
#include <functional>

namespace affordbench {

/// Runs body(i) for every i in [0, n) on min(threads, n) threads (at least one), each taking the
/// next unclaimed item, and calls after_each() (if given) once per item, e.g. to advance a
/// progress bar. The first exception a body throws stops handing out items; it is rethrown as is
/// (an InputError stays an InputError) once every worker has finished its current item.
void ParallelFor(size_t n, int threads, const std::function<void(size_t)>& body,
                 const std::function<void()>& after_each = {});

}  // namespace affordbench
