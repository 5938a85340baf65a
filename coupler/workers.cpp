#include "coupler/workers.hpp"

#include <sched.h>

#include <algorithm>
#include <chrono>

namespace celeris::coupler {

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
  warm_.store(false);  // no thread spins for a run
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  for (auto& th : threads_) th.join();
}

namespace {
double seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
int64_t nanos() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}
/// One turn of a spin: the core to any other thread ready on it (the part being waited for may
/// be queued behind the spinning thread when the other cores are busy).
inline void relax() { sched_yield(); }
}  // namespace

void Workers::hold(int delta) {
  if (n_ == 1) return;
  holds_.fetch_add(delta);
  warm_.store(false);
}

void Workers::wake() {
  if (n_ == 1) return;
  warm_.store(true);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    ++woken_;
  }
  wake_.notify_all();
}

int Workers::work(uint32_t generation, const std::function<void(int)>& f, bool worker) {
  uint64_t cur = ticket_.load();
  int parts = 0;
  while (true) {
    // claim the next part of this generation, if any is left
    if (static_cast<uint32_t>(cur >> 32) != generation ||
        static_cast<int>(cur & 0xffffffffu) >= n_) {
      return parts;
    }
    if (!ticket_.compare_exchange_weak(cur, cur + 1)) continue;
    if (worker && parts == 0) {
      wake_ns_.fetch_add(nanos() - start_ns_.load());
      wakes_.fetch_add(1);
    }
    f(static_cast<int>(cur & 0xffffffffu));
    ++parts;
    if (remaining_.fetch_sub(1) == 1) {
      std::lock_guard<std::mutex> lock(mutex_);  // no lost wake-up of the caller
      done_.notify_all();
    }
    cur = ticket_.load();
  }
}

void Workers::run(const std::function<void(int)>& f) {
  const double t0 = seconds();
  ++stats_.runs;
  if (n_ == 1 || serial_) {
    for (int p = 0; p < n_; ++p) f(p);
    stats_.run_s += seconds() - t0;
    return;
  }
  uint32_t generation;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    generation = ++generation_;
    job_       = &f;
    remaining_.store(n_);
    start_ns_.store(nanos());
    ticket_.store(static_cast<uint64_t>(generation) << 32);
    published_.store(generation);
  }
  wake_.notify_all();
  const int mine = work(generation, f);
  stats_.extra_parts += std::max(0, mine - 1);
  const double t1 = seconds();
  // the others' parts are running: spin a while before sleeping (no wake-up to wait for)
  if (remaining_.load() != 0) {
    const int64_t until = nanos() + kWaitSpinNs;
    for (int i = 1; remaining_.load() != 0; ++i) {
      relax();
      if ((i & 7) == 0 && nanos() > until) break;
    }
  }
  std::unique_lock<std::mutex> lock(mutex_);
  done_.wait(lock, [this] { return remaining_.load() == 0; });
  job_ = nullptr;
  const double t2 = seconds();
  stats_.wait_s += t2 - t1;
  stats_.run_s += t2 - t0;
}

void Workers::loop() {
  uint32_t seen = 0, seen_woken = 0;
  while (true) {
    const std::function<void(int)>* job = nullptr;
    uint32_t generation = 0;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [&] { return stop_ || generation_ != seen || woken_ != seen_woken; });
      if (stop_) return;
      seen_woken = woken_;
      if (generation_ != seen) seen = generation = generation_, job = job_;
    }
    // a part claimed for this generation keeps its run (and *job) alive until it is done
    if (job) work(generation, *job, true);
    // while held (more runs of the phase to come): spin for the next run
    // (bounded), then take it by the lock as above
    const int64_t until = nanos() + kSpinNs;
    for (int i = 1; (holds_.load() > 0 || warm_.load()) && published_.load() == seen; ++i) {
      relax();
      if ((i & 7) == 0 && nanos() > until) break;
    }
  }
}

}  // namespace celeris::coupler
