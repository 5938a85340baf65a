// The latency of celeris' own socket (wire::Link: the adapter's and the daemon's, with its
// heartbeats) between two processes over ipc://, against which the coupled step's waiting is
// judged: the round trip of a header-only STEP answered by a header-only DATA, as the daemon and
// a participant exchange them every step, and the same with a 1 MiB array each way in frames;
// each by ZeroMQ alone and with the direct channel (docs/protocol.md §8: the participant's pipes,
// opened by the daemon's side through /proc/<pid>/fd at HELLO), and a bare pipe + poll round
// trip between the two processes for reference.
//   bench_link [--quick]
#include <poll.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "adapters/src/channel.hpp"
#include "adapters/src/link.hpp"

namespace {
using Clock = std::chrono::steady_clock;
using celeris::wire::ChannelOffer;
using celeris::wire::Link;
using celeris::wire::Message;
using celeris::wire::Type;

double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

Message withArray(Type t, size_t doubles) {
  Message m(t);
  if (doubles) {
    double* p = m.addF64("payload", {doubles});
    std::fill(p, p + doubles, 1.0);
  }
  return m;
}

/// Child: a DEALER Link that answers every STEP with a DATA of the same size; STOP ends it.
/// With `channel`, it offers its pipes in HELLO and uses them once WELCOME says so.
void echo(const std::string& ep, bool channel) {
  Link link(Link::Kind::Dealer, ep, "peer:0", {});
  std::unique_ptr<ChannelOffer> offer;
  Message hello(Type::Hello);
  std::vector<std::pair<std::string, std::string>> kv = {{"pid", std::to_string(getpid())}};
  if (channel) {
    offer = ChannelOffer::create();
    for (auto& p : offer->helloKeys()) kv.push_back(p);
  }
  hello.text = celeris::wire::keyValueText(kv);
  link.send("", std::move(hello));
  while (true) {
    auto ev = link.receive(5000);
    if (ev.kind == Link::Event::Kind::Timeout) return;
    if (ev.kind != Link::Event::Kind::Message) continue;
    if (ev.message.type == Type::Stop) return;
    if (ev.message.type == Type::Welcome) {
      if (offer && ev.message.keyValues()["channel"] == "pipe") {
        int r = -1, w = -1;
        offer->take(r, w);
        link.attachChannel("", r, w);
      }
      offer.reset();
      continue;
    }
    const auto* a = ev.message.find("payload");
    link.send("", withArray(Type::Data, a ? a->count() : 0));
  }
}

/// A bare pipe + poll round trip of `bytes` bytes between two processes, s.
double pipeTrip(int reps, size_t bytes) {
  int a[2], b[2];
  if (pipe(a) != 0 || pipe(b) != 0) return 0;
  std::vector<char> buf(bytes);
  auto xfer = [&](int in, int out) {
    pollfd p{in, POLLIN, 0};
    size_t got = 0;
    while (got < bytes) {
      poll(&p, 1, 5000);
      const ssize_t r = read(in, buf.data() + got, bytes - got);
      if (r <= 0) return false;
      got += static_cast<size_t>(r);
    }
    return write(out, buf.data(), bytes) == static_cast<ssize_t>(bytes);
  };
  const pid_t child = fork();
  if (child == 0) {
    for (int i = 0; i < reps; ++i) {
      if (!xfer(a[0], b[1])) break;
    }
    _exit(0);
  }
  const auto t = Clock::now();
  for (int i = 0; i < reps; ++i) {
    if (write(a[1], buf.data(), bytes) != static_cast<ssize_t>(bytes)) break;
    pollfd p{b[0], POLLIN, 0};
    size_t got = 0;
    while (got < bytes) {
      poll(&p, 1, 5000);
      const ssize_t r = read(b[0], buf.data() + got, bytes - got);
      if (r <= 0) break;
      got += static_cast<size_t>(r);
    }
  }
  const double dt = since(t) / reps;
  int status = 0;
  waitpid(child, &status, 0);
  for (int fd : {a[0], a[1], b[0], b[1]}) close(fd);
  return dt;
}

int bench(bool quick, bool channel) {
  const std::string ep = "ipc:///tmp/celeris-bench-link-" + std::to_string(getpid()) + ".sock";
  Link router(Link::Kind::Router, ep, "", {});
  const pid_t child = fork();
  if (child == 0) {
    echo(ep, channel);
    _exit(0);
  }
  std::string peer;
  while (peer.empty()) {
    auto ev = router.receive(5000);
    if (ev.kind == Link::Event::Kind::Timeout) {
      std::fprintf(stderr, "bench_link: the child did not connect\n");
      return 1;
    }
    if (ev.kind != Link::Event::Kind::Message) continue;
    peer = ev.peer;
    // as the daemon's hello(): open the offered pipes, WELCOME by ZeroMQ, then the channel
    auto kv = ev.message.keyValues();
    int r = -1, w = -1;
    std::string how = "zmq";
    if (channel && celeris::wire::channelOffered(kv)) {
      celeris::wire::openChannel(kv, r, w);
      how = "pipe";
    }
    Message welcome(Type::Welcome);
    welcome.text = celeris::wire::keyValueText({{"channel", how}});
    router.send(peer, std::move(welcome));
    if (how == "pipe") router.attachChannel(peer, r, w);
  }
  router.watch(peer);
  double in_send = 0;
  auto trip = [&](size_t doubles, int reps) {
    in_send = 0;
    const auto t = Clock::now();
    for (int i = 0; i < reps; ++i) {
      const auto ts = Clock::now();
      router.send(peer, withArray(Type::Step, doubles));
      in_send += since(ts);
      while (true) {
        auto ev = router.receive(5000);
        if (ev.kind == Link::Event::Kind::Message) break;
        if (ev.kind == Link::Event::Kind::Timeout || ev.kind == Link::Event::Kind::PeerLost) {
          std::fprintf(stderr, "bench_link: no answer\n");
          std::exit(1);
        }
      }
    }
    return since(t) / reps;
  };
  trip(0, 50);
  std::printf("wire::Link between two processes over ipc:// (STEP answered by DATA), %s:\n",
              channel ? "with the direct channel (pipes)" : "ZeroMQ only");
  const int n0 = quick ? 2000 : 20000;
  const double rt0 = trip(0, n0);
  std::printf("  round trip, header only: %.1f us (of which in send() %.1f us)\n", 1e6 * rt0,
              1e6 * in_send / n0);
  trip(131072, 5);
  std::printf("  round trip, 1 MiB each way in frames: %.1f us\n", 1e6 * trip(131072, quick ? 200 : 2000));
  if (channel) {
    std::printf("  messages through the channel: %llu sent, %llu received\n",
                static_cast<unsigned long long>(router.sent().channel_messages),
                static_cast<unsigned long long>(router.received().channel_messages));
  }
  router.send(peer, Message(Type::Stop));
  int status = 0;
  waitpid(child, &status, 0);
  return 0;
}
}  // namespace

int main(int argc, char** argv) {
  const bool quick = argc > 1 && std::string(argv[1]) == "--quick";
  if (bench(quick, false) != 0 || bench(quick, true) != 0) return 1;
  const int n = quick ? 2000 : 20000;
  pipeTrip(50, 48);
  std::printf("bare pipe + poll round trip between two processes, 48 bytes: %.1f us\n",
              1e6 * pipeTrip(n, 48));
  return 0;
}
