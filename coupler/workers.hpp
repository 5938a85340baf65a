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

  /// While a Hold lives, the other threads are kept awake between runs: after a part they spin
  /// (up to kSpinNs) for the next run instead of sleeping, so that the runs of one coupling
  /// phase after the first do not each wait for a thread's wake-up (~10-20 us here). Not woken
  /// when the hold starts: a woken thread may preempt the caller on its core. Holds nest.
  class Hold {
  public:
    explicit Hold(Workers& w) : w_(w) { w_.hold(+1); }
    ~Hold() { w_.hold(-1); }
    Hold(const Hold&) = delete;
    Hold& operator=(const Hold&) = delete;

  private:
    Workers& w_;
  };
  /// While a Serial lives, run() calls f(0), f(1), ... in turn on the calling thread alone (the
  /// same parts, so the same results): for work done while a solver has the other cores.
  class Serial {
  public:
    explicit Serial(Workers& w) : w_(w), was_(w.serial_) { w_.serial_ = true; }
    ~Serial() { w_.serial_ = was_; }
    Serial(const Serial&) = delete;
    Serial& operator=(const Serial&) = delete;

  private:
    Workers& w_;
    bool was_;
  };
  /// Wake the other threads now to spin (up to kSpinNs) for a run coming soon: the caller's
  /// serial work before it hides their wake-up. A Hold starting takes over.
  void wake();
  /// Undo wake() when no run follows (the threads spinning for it sleep).
  void rest() { warm_.store(false); }

  /// The longest a held thread spins for the next run, and the calling thread for the others'
  /// parts, before sleeping.
  static constexpr int64_t kSpinNs = 1'000'000, kWaitSpinNs = 200'000;
  /// The thread count `threads` resolves to (0: min(2, hardware threads)).
  static int resolve(int threads);

  /// Wall seconds the calling thread spent in run() (every part included), and of them waiting
  /// for another thread's part once no part was left to claim (the imbalance and the workers'
  /// wake-up); the parts the calling thread ran itself beyond its first (a worker late).
  struct Stats {
    long runs = 0, extra_parts = 0;
    double run_s = 0, wait_s = 0;
    double wake_s = 0;  ///< from a run's start to the other threads' first claim (summed)
    long wakes    = 0;  ///< the claims wake_s sums
  };
  Stats stats() const {
    Stats s = stats_;
    s.wake_s = 1e-9 * static_cast<double>(wake_ns_.load());
    s.wakes  = wakes_.load();
    return s;
  }

private:
  void loop();
  void hold(int delta);
  /// Run unclaimed parts of run `generation` until none is left.
  /// Returns the number of parts this thread ran.
  int work(uint32_t generation, const std::function<void(int)>& f, bool worker = false);

  int n_ = 1;
  bool serial_ = false;  ///< Serial: every part on the calling thread
  std::vector<std::thread> threads_;
  std::mutex mutex_;
  std::condition_variable wake_, done_;
  const std::function<void(int)>* job_ = nullptr;  ///< guarded by mutex_
  uint32_t generation_ = 0;                        ///< guarded by mutex_
  bool stop_ = false;                              ///< guarded by mutex_
  /// generation << 32 | the next unclaimed part: a part is claimed for one generation only
  std::atomic<uint64_t> ticket_{0};
  std::atomic<int> remaining_{0};  ///< parts of the current run not finished
  Stats stats_;                    ///< the calling thread's only
  std::atomic<int64_t> start_ns_{0}, wake_ns_{0};
  std::atomic<int> holds_{0};
  std::atomic<bool> warm_{false};  ///< wake(): spin before any hold
  uint32_t woken_ = 0;             ///< guarded by mutex_: increases with every wake()
  std::atomic<uint32_t> published_{0};  ///< generation_, for the spinning threads
  std::atomic<long> wakes_{0};
};

/// [begin, end) of part t of n equal parts of [0, count).
inline void splitRange(size_t count, int t, int n, size_t& begin, size_t& end) {
  begin = count * static_cast<size_t>(t) / static_cast<size_t>(n);
  end   = count * static_cast<size_t>(t + 1) / static_cast<size_t>(n);
}

}  // namespace celeris::coupler
