// Bulk arrays through a shared-memory segment (docs/protocol.md §7), in one process: the segment
// created and opened again through /proc/self/fd as the daemon opens a participant's. Checks
// that the arrays arrive byte for byte without frames, that a held region is never overwritten
// and a released one is reused, that the segment grows for a larger message, and that bad
// descriptors (offset past the end, a stale or foreign region, no segment) are errors naming
// what is wrong, never a read out of bounds.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstring>
#include <string>
#include <vector>

#include "adapters/src/shm.hpp"
#include "adapters/src/wire.hpp"

using namespace celeris::wire;

namespace {

struct Pair {
  std::shared_ptr<Segment> mine;
  std::shared_ptr<SegmentWriter> writer;
  SegmentReader reader{nullptr};
  explicit Pair(size_t bytes = Segment::kHeaderBytes + (1 << 20)) {
    mine   = Segment::create("test", bytes);
    writer = std::make_shared<SegmentWriter>(mine);
    reader.seg = Segment::open(getpid(), mine->fd(), mine->token());
  }
};

Message stepMessage(const std::shared_ptr<SegmentWriter>& w, long step, size_t n, double seed) {
  Message m(Type::Step);
  m.step = step;
  m.time = 1e-6 * step;
  m.dt   = 1e-6;
  if (w) m.useSegment(w);
  int64_t* lo = m.addI64("cells_lo", {3});
  for (int d = 0; d < 3; ++d) lo[d] = d + step;
  double* f = m.addF64("node_force", {n, 3});
  for (size_t i = 0; i < 3 * n; ++i) f[i] = seed + 0.5 * static_cast<double>(i);
  m.text = "";
  return m;
}

/// The offset of array i's segment entry in the header frame of a message of n arrays.
size_t entryAt(size_t n, size_t i) { return 48 + 64 * n + 32 + 16 * i; }

std::string decodeError(std::vector<zmq::message_t>&& frames, SegmentReader* r) {
  try {
    Message::decode(std::move(frames), r);
  } catch (const ProtocolError& e) {
    return e.what();
  }
  return "";
}

std::vector<zmq::message_t> copyFrames(const std::vector<zmq::message_t>& f) {
  std::vector<zmq::message_t> out;
  for (const auto& m : f) out.emplace_back(m.data(), m.size());
  return out;
}
}  // namespace

TEST(WireShm, ArraysArriveInPlaceByteForByteAndMatchTheFramePath) {
  Pair p;
  auto frames_shm = stepMessage(p.writer, 7, 5000, 3.25).encode();
  auto frames_zmq = stepMessage(nullptr, 7, 5000, 3.25).encode();
  ASSERT_EQ(frames_shm.size(), 1u);  // the header only: both arrays are in the segment
  ASSERT_EQ(frames_zmq.size(), 3u);
  Message a = Message::decode(std::move(frames_shm), &p.reader);
  Message b = Message::decode(std::move(frames_zmq), nullptr);
  EXPECT_EQ(a.segmentArrays(), 2u);
  EXPECT_EQ(b.segmentArrays(), 0u);
  EXPECT_EQ(a.step, 7);
  for (const char* name : {"cells_lo", "node_force"}) {
    const ArrayView* x = a.find(name);
    const ArrayView* y = b.find(name);
    ASSERT_TRUE(x && y);
    ASSERT_EQ(x->bytes, y->bytes);
    EXPECT_EQ(std::memcmp(x->data, y->data, x->bytes), 0) << name;
    // read in place: the view points into the receiver's own mapping of the segment
    const auto* d = static_cast<const uint8_t*>(x->data);
    EXPECT_GE(d, p.reader.seg->base() + Segment::kHeaderBytes);
    EXPECT_LT(d, p.reader.seg->base() + p.reader.seg->size());
    EXPECT_EQ(reinterpret_cast<uintptr_t>(d) % 64, 0u);
  }
  EXPECT_EQ(a.f64("node_force", {5000, 3})[14999], 3.25 + 0.5 * 14999);
}

TEST(WireShm, AHeldRegionIsNeverOverwrittenAndAReleasedOneIsReused) {
  Pair p;
  auto first = Message::decode(stepMessage(p.writer, 1, 1000, 1.0).encode(), &p.reader);
  const void* first_data = first.find("node_force")->data;
  // the receiver still holds step 1: step 2 goes elsewhere, step 1's values stay
  auto second = Message::decode(stepMessage(p.writer, 2, 1000, 2.0).encode(), &p.reader);
  EXPECT_NE(second.find("node_force")->data, first_data);
  EXPECT_EQ(first.f64("node_force", {1000, 3})[0], 1.0);
  EXPECT_EQ(second.f64("node_force", {1000, 3})[0], 2.0);
  // released: step 3 reuses step 1's place
  { Message gone = std::move(first); }
  auto third = Message::decode(stepMessage(p.writer, 3, 1000, 3.0).encode(), &p.reader);
  EXPECT_EQ(third.find("node_force")->data, first_data);
  EXPECT_EQ(second.f64("node_force", {1000, 3})[0], 2.0);
  EXPECT_EQ(third.f64("node_force", {1000, 3})[0], 3.0);
}

TEST(WireShm, TheSegmentGrowsForALargerMessage) {
  Pair p(Segment::kHeaderBytes + 4096);
  // 1 MB does not fit 4 kB: that array goes by frame, the next message finds a grown segment
  auto big1 = stepMessage(p.writer, 1, 40000, 5.0).encode();
  EXPECT_EQ(big1.size(), 2u);
  auto m1 = Message::decode(std::move(big1), &p.reader);
  EXPECT_EQ(m1.segmentArrays(), 1u);
  EXPECT_EQ(m1.f64("node_force", {40000, 3})[119999], 5.0 + 0.5 * 119999);
  auto big2 = stepMessage(p.writer, 2, 40000, 6.0).encode();
  EXPECT_EQ(big2.size(), 1u);
  auto m2 = Message::decode(std::move(big2), &p.reader);
  EXPECT_GT(p.reader.seg->size(), size_t(40000 * 24));
  EXPECT_EQ(m2.f64("node_force", {40000, 3})[119999], 6.0 + 0.5 * 119999);
}

TEST(WireShm, AnOffsetPastTheEndIsRejectedNamingTheArray) {
  Pair p;
  auto frames = stepMessage(p.writer, 4, 100, 1.0).encode();
  const uint64_t far = uint64_t(1) << 40;
  std::memcpy(static_cast<uint8_t*>(frames[0].data()) + entryAt(2, 1), &far, 8);
  const std::string e = decodeError(std::move(frames), &p.reader);
  EXPECT_NE(e.find("node_force"), std::string::npos) << e;
  EXPECT_NE(e.find("outside"), std::string::npos) << e;
}

TEST(WireShm, ARegionPastTheSegmentIsRejected) {
  Pair p;
  auto frames = stepMessage(p.writer, 4, 100, 1.0).encode();
  const uint64_t far = (uint64_t(1) << 33) + 4096;  // inside the reservation, past the file
  std::memcpy(static_cast<uint8_t*>(frames[0].data()) + 48 + 64 * 2 + 8, &far, 8);
  const std::string e = decodeError(std::move(frames), &p.reader);
  EXPECT_NE(e.find("not inside the segment"), std::string::npos) << e;
}

TEST(WireShm, AStaleOrForeignRegionIsRejected) {
  Pair p;
  auto frames = stepMessage(p.writer, 5, 100, 1.0).encode();
  auto again  = copyFrames(frames);
  { auto ok = Message::decode(std::move(frames), &p.reader); }
  // the same header again: its sequence number is not past the last one read
  EXPECT_NE(decodeError(std::move(again), &p.reader).find("stale"), std::string::npos);
  // a header whose step does not match the region's header
  auto next = stepMessage(p.writer, 6, 100, 1.0).encode();
  const int64_t other = 99;
  std::memcpy(static_cast<uint8_t*>(next[0].data()) + 16, &other, 8);
  const std::string e = decodeError(std::move(next), &p.reader);
  EXPECT_NE(e.find("stale or foreign"), std::string::npos) << e;
}

TEST(WireShm, SegmentArraysWithoutASegmentAreRejected) {
  Pair p;
  auto frames = stepMessage(p.writer, 1, 10, 1.0).encode();
  const std::string e = decodeError(std::move(frames), nullptr);
  EXPECT_NE(e.find("no segment was set up"), std::string::npos) << e;
}

TEST(WireShm, AnUnsealedOrWrongSegmentIsRefused) {
  Pair p;
  EXPECT_THROW(Segment::open(getpid(), p.mine->fd(), std::string(32, '0')), celeris::CommError);
  EXPECT_THROW(Segment::open(getpid(), 0, p.mine->token()), celeris::CommError);  // stdin
}
