#include "coupler/workers.hpp"

#include <algorithm>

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
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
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
      done_.notify_all();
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
  {
    std::lock_guard<std::mutex> lock(mutex_);
    generation = ++generation_;
    job_       = &f;
    remaining_.store(n_);
    ticket_.store(static_cast<uint64_t>(generation) << 32);
  }
  wake_.notify_all();
  work(generation, f);
  std::unique_lock<std::mutex> lock(mutex_);
  done_.wait(lock, [this] { return remaining_.load() == 0; });
  job_ = nullptr;
}

void Workers::loop() {
  uint32_t seen = 0;
  while (true) {
    const std::function<void(int)>* job;
    uint32_t generation;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation = generation_;
      job  = job_;
    }
    // a part claimed for this generation keeps its run (and *job) alive until it is done
    if (job) work(generation, *job);
  }
}

}  // namespace celeris::coupler
