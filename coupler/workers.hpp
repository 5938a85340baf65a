// A fixed pool of threads for the coupler's kernels (coupling.threads). In the staggered loop the
// solvers wait while the coupler computes, so the coupler may use their cores. The pool is
// created once; run(f) calls f(p) once for every part p = 0 .. size() - 1 and returns when every
// call has returned. The parts are claimed by whichever thread comes first, the calling thread
// included: when a worker is not scheduled (the cores are busy with other processes), the caller
// runs its part too instead of waiting for it. The kernels split their work by part in a fixed
// way, so the results do not depend on which thread ran which part (docs/coupling.md,
// Performance).
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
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

  /// The number of threads, and of the parts run() splits the work into.
  int size() const { return n_; }
  /// f(p) for every part p in [0, size()); f must not throw.
  void run(const std::function<void(int)>& f);
  /// The thread count `threads` resolves to (0: min(2, hardware threads)).
  static int resolve(int threads);

private:
  void loop();
  /// Run unclaimed parts of run `generation` until none is left.
  void work(uint32_t generation, const std::function<void(int)>& f);

  int n_ = 1;
  std::vector<std::thread> threads_;
  std::mutex mutex_;
  std::condition_variable wake_, done_;
  const std::function<void(int)>* job_ = nullptr;  ///< guarded by mutex_
  uint32_t generation_ = 0;                        ///< guarded by mutex_
  bool stop_ = false;                              ///< guarded by mutex_
  /// generation << 32 | the next unclaimed part: a part is claimed for one generation only
  std::atomic<uint64_t> ticket_{0};
  std::atomic<int> remaining_{0};  ///< parts of the current run not finished
};

/// [begin, end) of part t of n equal parts of [0, count).
inline void splitRange(size_t count, int t, int n, size_t& begin, size_t& end) {
  begin = count * static_cast<size_t>(t) / static_cast<size_t>(n);
  end   = count * static_cast<size_t>(t + 1) / static_cast<size_t>(n);
}

}  // namespace celeris::coupler
