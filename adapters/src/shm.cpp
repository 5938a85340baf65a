#include "adapters/src/shm.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <random>

#include "core/error.hpp"
#include "core/log.hpp"

namespace celeris::wire {

namespace {
constexpr char kSegMagic[4] = {'C', 'L', 'S', 'G'};
constexpr uint32_t kLayout  = 1;
constexpr size_t kTokenAt   = 8;   // 32 ASCII hex digits
constexpr size_t kAckAt     = 64;  // kAcks uint64 entries
static_assert(kAckAt + 8 * Segment::kAcks <= Segment::kHeaderBytes);

std::atomic<uint64_t>* ackSlot(uint8_t* base, uint64_t seq) {
  static_assert(sizeof(std::atomic<uint64_t>) == 8 && std::atomic<uint64_t>::is_always_lock_free);
  return reinterpret_cast<std::atomic<uint64_t>*>(base + kAckAt) + (seq % Segment::kAcks);
}

size_t roundUp(size_t v, size_t to) { return (v + to - 1) / to * to; }

/// Map the whole reservation: pages past the file's end are never touched (every offset is
/// checked against size() first), and growing the file needs no new mapping.
uint8_t* mapReserve(int fd) {
  void* p = mmap(nullptr, Segment::kReserve, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_NORESERVE,
                 fd, 0);
  return p == MAP_FAILED ? nullptr : static_cast<uint8_t*>(p);
}
}  // namespace

std::string randomToken() {
  std::random_device rd;
  std::string s;
  static const char hex[] = "0123456789abcdef";
  for (int i = 0; i < 8; ++i) {
    const uint32_t v = rd();
    for (int k = 0; k < 4; ++k) s += hex[(v >> (4 * k)) & 15];
  }
  return s;
}

Segment::~Segment() {
  if (base_) munmap(base_, kReserve);
  if (fd_ >= 0) ::close(fd_);
}

std::shared_ptr<Segment> Segment::create(const std::string& label, size_t bytes) {
  std::shared_ptr<Segment> s(new Segment);
  s->fd_ = memfd_create(("celeris-" + label).c_str(), MFD_CLOEXEC | MFD_ALLOW_SEALING);
  if (s->fd_ < 0) throw CommError(strf("memfd_create: %s", std::strerror(errno)));
  bytes = std::max(roundUp(bytes, 4096), kHeaderBytes);
  if (ftruncate(s->fd_, static_cast<off_t>(bytes)) != 0) {
    throw CommError(strf("memfd of %zu bytes: %s", bytes, std::strerror(errno)));
  }
  // sealed against shrinking: a page the peer has mapped never goes away under it
  if (fcntl(s->fd_, F_ADD_SEALS, F_SEAL_SHRINK | F_SEAL_SEAL) != 0) {
    throw CommError(strf("sealing the memfd: %s", std::strerror(errno)));
  }
  s->base_ = mapReserve(s->fd_);
  if (!s->base_) throw CommError(strf("mmap of the memfd: %s", std::strerror(errno)));
  s->size_  = bytes;
  s->token_ = randomToken();
  std::memcpy(s->base_, kSegMagic, 4);
  std::memcpy(s->base_ + 4, &kLayout, 4);
  std::memcpy(s->base_ + kTokenAt, s->token_.data(), 32);
  return s;
}

int openPeerFd(long pid, long fd, int flags, std::string& path, struct stat& st) {
  path        = strf("/proc/%ld/fd/%ld", pid, fd);
  const int f = ::open(path.c_str(), flags | O_CLOEXEC);
  if (f < 0) throw CommError(strf("cannot open %s: %s", path.c_str(), std::strerror(errno)));
  if (fstat(f, &st) != 0) {
    const int err = errno;
    ::close(f);
    throw CommError(strf("cannot stat %s: %s", path.c_str(), std::strerror(err)));
  }
  return f;
}

std::shared_ptr<Segment> Segment::open(long pid, int fd, const std::string& token) {
  if (pid <= 0 || fd < 0 || token.size() != 32) {
    throw CommError(strf("bad segment announcement (pid %ld, fd %d, token of %zu characters)", pid,
                         fd, token.size()));
  }
  std::string path;
  struct stat st {};
  std::shared_ptr<Segment> s(new Segment);
  s->fd_ = openPeerFd(pid, fd, O_RDWR, path, st);
  if (!S_ISREG(st.st_mode) ||
      static_cast<size_t>(st.st_size) < kHeaderBytes) {
    throw CommError(strf("%s is not a segment", path.c_str()));
  }
  // only a memfd sealed against shrinking is safe to read in place
  const int seals = fcntl(s->fd_, F_GET_SEALS);
  if (seals < 0 || !(seals & F_SEAL_SHRINK)) {
    throw CommError(strf("%s is not sealed against shrinking", path.c_str()));
  }
  s->base_ = mapReserve(s->fd_);
  if (!s->base_) throw CommError(strf("mmap of %s: %s", path.c_str(), std::strerror(errno)));
  s->size_ = static_cast<size_t>(st.st_size);
  uint32_t layout = 0;
  std::memcpy(&layout, s->base_ + 4, 4);
  if (std::memcmp(s->base_, kSegMagic, 4) != 0 || layout != kLayout ||
      std::memcmp(s->base_ + kTokenAt, token.data(), 32) != 0) {
    throw CommError(strf("%s is not the announced segment (magic, layout or token differ)",
                         path.c_str()));
  }
  s->token_ = token;
  return s;
}

size_t Segment::size(size_t at_least) {
  if (at_least > size_) {
    struct stat st {};
    if (fstat(fd_, &st) == 0) size_ = std::min(static_cast<size_t>(st.st_size), kReserve);
  }
  return size_;
}

bool Segment::grow(size_t bytes) {
  bytes = roundUp(bytes, size_t(1) << 20);
  if (bytes > kReserve) return false;
  if (bytes <= size(bytes)) return true;
  if (ftruncate(fd_, static_cast<off_t>(bytes)) != 0) {
    log::warn("shared-memory segment: cannot grow to %zu bytes (%s); arrays go by frames",
              bytes, std::strerror(errno));
    return false;
  }
  size_ = bytes;
  return true;
}

void Segment::release(uint64_t seq) { ackSlot(base_, seq)->store(seq, std::memory_order_release); }

bool Segment::released(uint64_t seq) const {
  return ackSlot(base_, seq)->load(std::memory_order_acquire) == seq;
}

bool SegmentWriter::begin(Placement& p) {
  if (open_) return false;
  held_.erase(std::remove_if(held_.begin(), held_.end(),
                             [&](const Held& h) { return seg_->released(h.seq); }),
              held_.end());
  if (held_.size() >= kMaxOutstanding) return false;
  // Regions sit in slots of 1.5 x the largest message so far (a message alternating with the
  // one its receiver still holds goes back and forth between slots 0 and 1, the same pages every
  // step); the first slot that no held region overlaps, the segment grown to hold it. The
  // message may run past its slot up to the next held region or the segment's end.
  const size_t hw = std::max(high_water_, Segment::kRegionHeader + Segment::kAlign);
  if (slot_ < hw) slot_ = roundUp(hw + hw / 2, Segment::kAlign);
  size_t start = Segment::kHeaderBytes;
  for (;;) {
    bool clash = false;
    for (const Held& h : held_) {
      if (h.offset < start + slot_ && start < h.offset + h.bytes) clash = true;
    }
    if (!clash) break;
    start += slot_;
  }
  if (start + slot_ > seg_->size() && !seg_->grow(start + slot_)) return false;
  size_t limit = seg_->size();
  for (const Held& h : held_) {
    if (h.offset >= start) limit = std::min(limit, h.offset);
  }
  const size_t best_lo = start, best_hi = limit;
  if (best_hi <= best_lo || best_hi - best_lo < Segment::kRegionHeader) return false;
  p.seq    = next_seq_++;
  p.offset = best_lo;
  p.cur    = best_lo + Segment::kRegionHeader;
  p.limit  = best_hi;
  p.wanted = Segment::kRegionHeader;
  open_    = true;
  return true;
}

void SegmentWriter::commit(const Placement& p) {
  open_       = false;
  high_water_ = std::max(high_water_, p.wanted);
  held_.push_back({p.seq, p.offset, p.cur - p.offset});
  ++sent_;
}

void SegmentWriter::abandon(const Placement& p) {
  open_       = false;
  high_water_ = std::max(high_water_, p.wanted);
}

}  // namespace celeris::wire
