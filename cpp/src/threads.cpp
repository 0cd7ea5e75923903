// The engine's one thread pool (detail/threads.hpp).
#include "detail/threads.hpp"

#include <algorithm>
#include <atomic>
#include <exception>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace vsplan::detail {

int resolve_threads(int threads, long work) {
  if (threads < 0) throw std::invalid_argument("threads: expected >= 0 (0 = all cores), got " + std::to_string(threads));
  long n = threads;
  if (n == 0) n = std::max(1u, std::thread::hardware_concurrency());
  return static_cast<int>(std::max(1L, std::min(n, work)));
}

void parallel_for(long n, int threads, const std::function<void(long)>& f) {
  if (n <= 0) return;
  std::vector<std::exception_ptr> errors(static_cast<std::size_t>(n));
  std::atomic<long> next{0};
  auto work = [&]() {
    for (long i = next++; i < n; i = next++) {
      try {
        f(i);
      } catch (...) {
        errors[static_cast<std::size_t>(i)] = std::current_exception();
      }
    }
  };
  const int workers = static_cast<int>(std::min<long>(std::max(threads, 1), n));
  std::vector<std::thread> pool;
  pool.reserve(static_cast<std::size_t>(workers - 1));
  for (int w = 1; w < workers; ++w) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  for (auto& e : errors)
    if (e) std::rethrow_exception(e);
}

}  // namespace vsplan::detail
