// Is ZeroMQ ipc fast enough for the coupler's bulk arrays, or would shared memory pay?
// Measures, on this machine: memcpy bandwidth (in cache and out of cache), and a ROUTER/DEALER
// pair over ipc:// between two processes (the daemon/participant arrangement): one-way bulk
// throughput for message sizes of the coupled step, and the round-trip time of a small message;
// then the same through a shared segment as coupling.bulk: shm sends them (docs/protocol.md §7:
// the sender writes the array into the segment, ZeroMQ carries the header frame, the receiver
// decodes it and checks the descriptors; neither receiver reads the payload's bytes).
//   bench_transport [--quick]
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <algorithm>
#include <string>
#include <vector>
#include <zmq.hpp>

#include "adapters/src/shm.hpp"
#include "adapters/src/wire.hpp"

namespace {
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

double memcpyBandwidth(size_t bytes, int reps) {
  std::vector<char> a(bytes, 1), b(bytes, 0);
  std::memcpy(b.data(), a.data(), bytes);
  const auto t = Clock::now();
  for (int r = 0; r < reps; ++r) {
    a[r % bytes] = static_cast<char>(r);
    std::memcpy(b.data(), a.data(), bytes);
  }
  const double s = since(t);
  volatile char sink = b[bytes / 2];
  (void)sink;
  return bytes * double(reps) / s / 1e9;
}

/// Child: a DEALER that answers every message with a 1-byte ack. A message "shm <fd> <token>"
/// opens the parent's segment; after it, messages are Celeris messages decoded against it.
void echoChild(const std::string& ep) {
  zmq::context_t ctx(1);
  zmq::socket_t s(ctx, zmq::socket_type::dealer);
  s.set(zmq::sockopt::routing_id, "peer");
  s.connect(ep);
  s.send(zmq::str_buffer("hello"));
  std::unique_ptr<celeris::wire::SegmentReader> reader;
  while (true) {
    std::vector<zmq::message_t> frames;
    do {
      frames.emplace_back();
      if (!s.recv(frames.back())) frames.pop_back();
    } while (frames.empty() || frames.back().more());
    const zmq::message_t& m = frames[0];
    if (m.size() == 4 && std::memcmp(m.data(), "quit", 4) == 0) break;
    if (m.size() > 4 && std::memcmp(m.data(), "shm ", 4) == 0) {
      const std::string t = m.to_string();
      const int fd = std::atoi(t.c_str() + 4);
      const std::string token = t.substr(t.rfind(' ') + 1);
      reader = std::make_unique<celeris::wire::SegmentReader>(
          celeris::wire::Segment::open(getppid(), fd, token));
    } else if (reader) {
      auto msg = celeris::wire::Message::decode(std::move(frames), reader.get());
      (void)msg;
    }
    s.send(zmq::str_buffer("a"));
  }
}
}  // namespace

int main(int argc, char** argv) {
  const bool quick = argc > 1 && std::string(argv[1]) == "--quick";
  std::printf("memcpy bandwidth (one thread):\n");
  for (size_t kb : {256ul, 1024ul, 16384ul, 65536ul}) {
    const int reps = static_cast<int>((quick ? 2e9 : 8e9) / (kb * 1024.0)) + 2;
    std::printf("  %7zu KiB: %6.2f GB/s\n", kb, memcpyBandwidth(kb * 1024, reps));
  }
  const std::string ep = "ipc:///tmp/celeris-bench-" + std::to_string(getpid()) + ".sock";
  zmq::context_t ctx(1);
  zmq::socket_t r(ctx, zmq::socket_type::router);
  r.bind(ep);
  const pid_t child = fork();
  if (child == 0) {
    echoChild(ep);
    _exit(0);
  }
  zmq::message_t id, m;
  (void)r.recv(id);
  (void)r.recv(m);  // hello
  auto roundTrip = [&](size_t bytes, int reps) {
    std::vector<char> payload(bytes, 7);
    const auto t = Clock::now();
    for (int i = 0; i < reps; ++i) {
      zmq::message_t body(bytes);  // one copy into the frame, as the adapter does
      std::memcpy(body.data(), payload.data(), bytes);
      r.send(zmq::str_buffer("peer"), zmq::send_flags::sndmore);
      r.send(body, zmq::send_flags::none);
      zmq::message_t rid, ack;
      (void)r.recv(rid);
      (void)r.recv(ack);
    }
    return since(t) / reps;
  };
  std::printf("ZeroMQ ipc between two processes (ROUTER -> DEALER, 1-byte ack back):\n");
  const double rtt = roundTrip(64, quick ? 2000 : 20000);
  std::printf("  round trip of a 64-byte message: %.1f us\n", rtt * 1e6);
  for (size_t kb : {64ul, 480ul, 1440ul, 4096ul, 16384ul}) {
    const int reps = static_cast<int>((quick ? 4e8 : 4e9) / (kb * 1024.0)) + 5;
    const double t = roundTrip(kb * 1024, reps);
    const double gbs = kb * 1024.0 / (t - rtt) / 1e9;
    std::printf("  %6zu KiB: %8.1f us per message, %5.2f GB/s (after the round trip)\n", kb, t * 1e6,
                gbs);
  }
  // the same payloads through a shared segment: one memcpy into the segment, a header frame
  auto seg    = celeris::wire::Segment::create("bench", celeris::wire::Segment::kHeaderBytes);
  auto writer = std::make_shared<celeris::wire::SegmentWriter>(seg);
  {
    const std::string hello = "shm " + std::to_string(seg->fd()) + " " + seg->token();
    r.send(zmq::str_buffer("peer"), zmq::send_flags::sndmore);
    r.send(zmq::buffer(hello), zmq::send_flags::none);
    zmq::message_t rid, ack;
    (void)r.recv(rid);
    (void)r.recv(ack);
  }
  long step = 0, framed = 0;
  auto segmentTrip = [&](size_t bytes, int reps) {
    std::vector<char> payload(bytes, 7);
    const auto t = Clock::now();
    for (int i = 0; i < reps; ++i) {
      celeris::wire::Message msg(celeris::wire::Type::Step);
      msg.step = ++step;
      msg.useSegment(writer);
      void* dst = msg.addRaw("payload", celeris::wire::DType::U8, {bytes});
      std::memcpy(dst, payload.data(), bytes);
      framed += msg.segmentArrays() == 0;
      auto frames = msg.encode();
      r.send(zmq::str_buffer("peer"), zmq::send_flags::sndmore);
      for (size_t f = 0; f < frames.size(); ++f) {
        r.send(frames[f], f + 1 < frames.size() ? zmq::send_flags::sndmore : zmq::send_flags::none);
      }
      zmq::message_t rid, ack;
      (void)r.recv(rid);
      (void)r.recv(ack);
    }
    return since(t) / reps;
  };
  std::printf("shared segment (coupling.bulk: shm; array in the segment, header frame by ipc):\n");
  segmentTrip(64, 50);  // grows the segment
  const double srtt = segmentTrip(64, quick ? 2000 : 20000);
  std::printf("  round trip of a 64-byte array: %.1f us\n", srtt * 1e6);
  for (size_t kb : {64ul, 480ul, 1440ul, 4096ul, 16384ul}) {
    const int reps = static_cast<int>((quick ? 4e8 : 4e9) / (kb * 1024.0)) + 5;
    segmentTrip(kb * 1024, 3);  // grows the segment (the first goes by frame), faults pages in
    framed = 0;
    const double t = segmentTrip(kb * 1024, reps);
    if (framed) std::printf("  (%ld of %d messages went by frame)\n", framed, reps);
    std::printf("  %6zu KiB: %8.1f us per message, %5.2f GB/s (after the round trip)\n", kb,
                t * 1e6, kb * 1024.0 / std::max(t - srtt, 1e-9) / 1e9);
  }
  r.send(zmq::str_buffer("peer"), zmq::send_flags::sndmore);
  r.send(zmq::str_buffer("quit"));
  int status = 0;
  waitpid(child, &status, 0);
  unlink(ep.substr(6).c_str());
  return 0;
}
