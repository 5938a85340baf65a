// Shared-memory segments for the bulk arrays of STEP and DATA between processes on one host
// (docs/protocol.md §7). A segment is an anonymous memfd that the participant creates, one per
// direction per rank; the daemon opens it through /proc/<pid>/fd/<fd> at HELLO. It has no name
// anywhere (nothing in /dev/shm to leak: the memory goes with the last process that maps it), it
// is sealed against shrinking (a mapped page never disappears under a reader), and it grows when
// a message needs more. The ZeroMQ header frame still carries every message; it says where in
// the segment each array lies, and the receiver checks that against the segment before reading.
//
// The sender writes its arrays straight into the segment (Message::addRaw hands out segment
// memory); the receiver reads them in place and, when the decoded Message is destroyed, marks its
// region released in the segment's ack table; the sender reuses only released regions. A region
// that is still held (a solver keeping a view) is never overwritten: the sender puts the next
// message elsewhere, grows the segment, or falls back to frames.
#pragma once

#include <sys/stat.h>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace celeris::wire {

class Segment {
public:
  static constexpr size_t kHeaderBytes = 4096;  ///< segment header; regions start after it
  static constexpr size_t kAcks        = 256;   ///< ack table entries (seq % kAcks)
  static constexpr size_t kRegionHeader = 64;   ///< at the start of every message's region
  static constexpr size_t kAlign       = 64;    ///< arrays are 64-byte aligned in the segment
  static constexpr size_t kReserve     = size_t(1) << 34;  ///< virtual size mapped: 16 GiB

  ~Segment();
  Segment(const Segment&)            = delete;
  Segment& operator=(const Segment&) = delete;

  /// A new segment of `bytes` (header included) with a random token. Throws CommError.
  static std::shared_ptr<Segment> create(const std::string& label, size_t bytes);
  /// The segment another process created: /proc/<pid>/fd/<fd>, checked against `token` (32 hex
  /// digits). Throws CommError saying why it could not be opened.
  static std::shared_ptr<Segment> open(long pid, int fd, const std::string& token);

  uint8_t* base() const { return base_; }
  int fd() const { return fd_; }
  const std::string& token() const { return token_; }
  /// The segment's current size (the file's; refreshed with fstat when `at_least` exceeds the
  /// size last seen, since the peer may have grown it).
  size_t size(size_t at_least = 0);
  /// Grow to at least `bytes` (never shrinks). Returns false when it cannot (past kReserve or
  /// the system refuses), leaving the size unchanged.
  bool grow(size_t bytes);

  /// The receiver releases the region of message `seq`; the sender asks whether it did.
  void release(uint64_t seq);
  bool released(uint64_t seq) const;

private:
  Segment() = default;
  int fd_        = -1;
  uint8_t* base_ = nullptr;
  size_t size_   = 0;
  std::string token_;
};

/// Where the message being built puts its arrays: [cur, limit) of the segment.
struct Placement {
  uint64_t seq   = 0;
  size_t offset  = 0;  ///< the region's start (its header)
  size_t cur     = 0;  ///< next free byte
  size_t limit   = 0;
  size_t wanted  = 0;  ///< bytes the message would have needed (arrays that did not fit too)
};

/// The sending side of a segment (one per peer and direction; used by one thread).
class SegmentWriter {
public:
  static constexpr size_t kMaxOutstanding = 32;  ///< unreleased regions before falling back
  explicit SegmentWriter(std::shared_ptr<Segment> s) : seg_(std::move(s)) {}

  /// Start a message: reclaim released regions and choose where it goes. False (frames for this
  /// message) when a message is already being built or too many regions are held.
  bool begin(Placement& p);
  /// The message was sent: its region [p.offset, p.cur) is held until the receiver releases it.
  void commit(const Placement& p);
  /// The message was dropped before it was sent.
  void abandon(const Placement& p);
  Segment& segment() { return *seg_; }
  uint64_t regionsSent() const { return sent_; }

private:
  struct Held {
    uint64_t seq;
    size_t offset, bytes;
  };
  std::shared_ptr<Segment> seg_;
  std::vector<Held> held_;
  uint64_t next_seq_ = 1, sent_ = 0;
  size_t high_water_ = 0;  ///< largest region a message wanted so far
  size_t slot_       = 0;  ///< regions start at multiples of it
  bool open_         = false;
};

/// The receiving side: the segment and the last sequence number read (they must increase).
struct SegmentReader {
  explicit SegmentReader(std::shared_ptr<Segment> s) : seg(std::move(s)) {}
  std::shared_ptr<Segment> seg;
  uint64_t last_seq = 0;
};

/// Held by a decoded Message whose arrays lie in a segment: releases the region when destroyed.
struct SegmentHold {
  std::shared_ptr<Segment> seg;
  uint64_t seq = 0;
  ~SegmentHold() {
    if (seg) seg->release(seq);
  }
};

/// 32 random hex digits.
std::string randomToken();

/// Open another process's descriptor through /proc/<pid>/fd/<fd> with `flags` (O_CLOEXEC added)
/// and fstat it into `st`; `path` gets the path. Throws CommError naming the path when it
/// cannot be opened or stat'ed (nothing left open).
int openPeerFd(long pid, long fd, int flags, std::string& path, struct stat& st);

}  // namespace celeris::wire
