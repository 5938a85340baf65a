// A stranger on the coupler's socket, for the fault tests: connects a DEALER with its own
// identity, sends a garbage frame and a header of a wrong protocol version, and checks that the
// daemon answers each with an ERROR (and keeps running); also a valid DATA from the stranger and
// one whose arrays claim to be in a shared segment never set up. Exit 0 when all were rejected.
//   coupler_intruder ENDPOINT [timeout_s]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <zmq.hpp>

#include "adapters/src/wire.hpp"

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: coupler_intruder ENDPOINT [timeout_s]\n");
    return 2;
  }
  const double timeout = argc > 2 ? std::atof(argv[2]) : 5.0;
  zmq::context_t ctx(1);
  zmq::socket_t s(ctx, zmq::socket_type::dealer);
  s.set(zmq::sockopt::routing_id, "intruder");
  s.set(zmq::sockopt::linger, 0);
  s.connect(argv[1]);
  int rejected = 0;
  auto expectError = [&](const char* what) {
    const auto t0 = std::chrono::steady_clock::now();
    while (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < timeout) {
      zmq::pollitem_t item{static_cast<void*>(s), 0, ZMQ_POLLIN, 0};
      zmq::poll(&item, 1, std::chrono::milliseconds(100));
      if (!(item.revents & ZMQ_POLLIN)) continue;
      std::vector<zmq::message_t> frames;
      while (true) {
        zmq::message_t m;
        (void)s.recv(m);
        const bool more = m.more();
        frames.push_back(std::move(m));
        if (!more) break;
      }
      try {
        auto msg = celeris::wire::Message::decode(std::move(frames));
        if (msg.type == celeris::wire::Type::Heartbeat) continue;
        std::printf("%s -> %s: %s\n", what, celeris::wire::typeName(msg.type), msg.text.c_str());
        if (msg.type == celeris::wire::Type::Error) ++rejected;
        return;
      } catch (const std::exception& e) {
        std::printf("%s -> undecodable reply: %s\n", what, e.what());
        return;
      }
    }
    std::printf("%s -> no reply within %.1f s\n", what, timeout);
  };
  // 1. garbage
  const char junk[] = "this is not a celeris message \x01\x02\x03";
  s.send(zmq::buffer(junk, sizeof(junk)));
  expectError("garbage frame");
  // 2. a well-formed header of protocol version 99
  celeris::wire::Message hello(celeris::wire::Type::Hello);
  hello.text = "participant=euler\nrank=0\n";
  auto frames = hello.encode();
  uint16_t v = 99;
  std::memcpy(static_cast<char*>(frames[0].data()) + 4, &v, 2);
  s.send(frames[0], zmq::send_flags::none);
  expectError("wrong-version frame");
  // 3. a valid DATA from a stranger
  celeris::wire::Message data(celeris::wire::Type::Data);
  data.addScalar("stable_dt", 1.0);
  auto f3 = data.encode();
  for (size_t i = 0; i < f3.size(); ++i) {
    s.send(f3[i], i + 1 < f3.size() ? zmq::send_flags::sndmore : zmq::send_flags::none);
  }
  expectError("DATA from a stranger");
  // 4. a DATA whose arrays claim to lie in a shared-memory segment (docs/protocol.md §7) that
  //    was never set up with this peer: rejected before anything is read
  {
    auto seg = celeris::wire::Segment::create("intruder", 1 << 16);
    auto w   = std::make_shared<celeris::wire::SegmentWriter>(seg);
    celeris::wire::Message m(celeris::wire::Type::Data);
    m.useSegment(w);
    m.addScalar("stable_dt", 1.0);
    auto f4 = m.encode();
    for (size_t i = 0; i < f4.size(); ++i) {
      s.send(f4[i], i + 1 < f4.size() ? zmq::send_flags::sndmore : zmq::send_flags::none);
    }
    expectError("DATA with a segment that was never set up");
  }
  std::printf("%d of 4 rejected\n", rejected);
  return rejected == 4 ? 0 : 1;
}
