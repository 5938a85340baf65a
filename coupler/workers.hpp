// A fixed pool of threads for the coupler's kernels (coupling.threads). In the staggered loop the
// solvers wait while the coupler computes, so the coupler may use their cores. The pool is
// created once; run(f) calls f(t) for t = 0 .. size() - 1 (t = 0 on the calling thread) and
// returns when every call has returned. The kernels split their work by t in a fixed way, so the
// results do not depend on scheduling (docs/coupling.md, Performance).
#pragma once

#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace celeris::coupler {

class Workers {
public:
  /// `threads` in all (the caller included); 0 picks min(2, hardware threads).
  explicit Workers(int threads);
  ~Workers();
  Workers(const Workers&) = delete;
  Workers& operator=(const Workers&) = delete;

  int size() const { return n_; }
  /// f(t) for every t in [0, size()), concurrently; f must not throw.
  void run(const std::function<void(int)>& f);
  /// The thread count `threads` resolves to (0: min(2, hardware threads)).
  static int resolve(int threads);

private:
  void loop(int t);

  int n_ = 1;
  std::vector<std::thread> threads_;
  std::mutex mutex_;
  std::condition_variable wake_, done_;
  const std::function<void(int)>* job_ = nullptr;
  long generation_ = 0;
  int pending_     = 0;
  bool stop_       = false;
};

/// [begin, end) of part t of n equal parts of [0, count).
inline void splitRange(size_t count, int t, int n, size_t& begin, size_t& end) {
  begin = count * static_cast<size_t>(t) / static_cast<size_t>(n);
  end   = count * static_cast<size_t>(t + 1) / static_cast<size_t>(n);
}

}  // namespace celeris::coupler
