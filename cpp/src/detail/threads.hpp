// The engine's one way of running work on threads (the planner's candidates, the Monte
// Carlos' blocks of runs, the PBVS runs). Private to the engine's sources (threads.cpp).
#pragma once

#include <functional>

namespace vsplan::detail {

/// Threads for `work` items: `threads` (0 = std::thread::hardware_concurrency()), at most
/// `work`, at least 1. Throws std::invalid_argument naming `threads` when it is negative.
int resolve_threads(int threads, long work);

/// Calls f(i) for every i in [0, n) on `threads` std::threads (the calling thread is one),
/// each taking the next index not yet taken, so uneven items keep every thread busy. After
/// all threads have joined, the exception of the lowest index that threw is rethrown.
void parallel_for(long n, int threads, const std::function<void(long)>& f);

}  // namespace vsplan::detail
