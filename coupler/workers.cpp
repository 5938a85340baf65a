#include "coupler/workers.hpp"

#include <algorithm>
#include <chrono>

namespace celeris::coupler {

namespace {
using Clock = std::chrono::steady_clock;
// how long a waiting thread spins before it sleeps: a worker between runs, the caller for the
// other parts (it has nothing else to do, and its core is idle otherwise)
constexpr auto kWorkerSpin = std::chrono::microseconds(30);
constexpr auto kCallerSpin = std::chrono::microseconds(200);

inline void relax() { __builtin_ia32_pause(); }

/// Spin until pred() or `span` has passed; returns pred().
template <typename Pred>
bool spinFor(Clock::duration span, Pred&& pred) {
  if (pred()) return true;
  const auto until = Clock::now() + span;
  while (true) {
    for (int i = 0; i < 32; ++i) {
      relax();
      if (pred()) return true;
    }
    if (Clock::now() >= until) return pred();
  }
}
}  // namespace

int Workers::resolve(int threads) {
  if (threads > 0) return threads;
  const unsigned hw = std::thread::hardware_concurrency();
  return std::max(1, std::min(2, static_cast<int>(hw)));
}

Workers::Workers(int threads) : n_(resolve(threads)) {
  threads_.reserve(n_ - 1);
  for (int t = 1; t < n_; ++t) threads_.emplace_back([this] { loop(); });
}

Workers::~Workers() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_.store(true);
  }
  wake_.notify_all();
  for (auto& th : threads_) th.join();
}

void Workers::work(uint32_t generation, const std::function<void(int)>& f) {
  uint64_t cur = ticket_.load();
  while (true) {
    // claim the next part of this generation, if any is left
    if (static_cast<uint32_t>(cur >> 32) != generation ||
        static_cast<int>(cur & 0xffffffffu) >= n_) {
      return;
    }
    if (!ticket_.compare_exchange_weak(cur, cur + 1)) continue;
    f(static_cast<int>(cur & 0xffffffffu));
    if (remaining_.fetch_sub(1) == 1) {
      std::lock_guard<std::mutex> lock(mutex_);  // no lost wake-up of the caller
      if (caller_waits_) done_.notify_all();
    }
    cur = ticket_.load();
  }
}

void Workers::run(const std::function<void(int)>& f) {
  if (n_ == 1) {
    f(0);
    return;
  }
  uint32_t generation;
  bool wake;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    generation = generation_.load() + 1;
    job_.store(&f);
    remaining_.store(n_);
    ticket_.store(static_cast<uint64_t>(generation) << 32);
    generation_.store(generation, std::memory_order_release);  // publishes the three above
    wake = sleeping_ > 0;
  }
  if (wake) wake_.notify_all();
  work(generation, f);
  if (!spinFor(kCallerSpin, [this] { return remaining_.load() == 0; })) {
    std::unique_lock<std::mutex> lock(mutex_);
    caller_waits_ = true;
    done_.wait(lock, [this] { return remaining_.load() == 0; });
    caller_waits_ = false;
  }
  job_.store(nullptr);
}

void Workers::loop() {
  uint32_t seen = 0;
  while (true) {
    auto fresh = [&] { return stop_.load() || generation_.load(std::memory_order_acquire) != seen; };
    if (!spinFor(kWorkerSpin, fresh)) {
      std::unique_lock<std::mutex> lock(mutex_);
      ++sleeping_;
      wake_.wait(lock, fresh);
      --sleeping_;
    }
    if (stop_.load()) return;
    const uint32_t generation = generation_.load(std::memory_order_acquire);
    seen = generation;
    // a part claimed for this generation keeps its run (and *job) alive until it is done; a job
    // of a later run read with an earlier generation finds no part to claim (work() checks)
    const std::function<void(int)>* job = job_.load();
    if (job) work(generation, *job);
  }
}

}  // namespace celeris::coupler
