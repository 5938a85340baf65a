// The latency of celeris' own socket (wire::Link: the adapter's and the daemon's, with its
// heartbeats) between two processes over ipc://, against which the coupled step's waiting is
// judged: the round trip of a header-only STEP answered by a header-only DATA, as the daemon and
// a participant exchange them every step, and the same with a 1 MiB array each way in frames.
//   bench_link [--quick]
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "adapters/src/link.hpp"

namespace {
using Clock = std::chrono::steady_clock;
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
void echo(const std::string& ep) {
  Link link(Link::Kind::Dealer, ep, "peer:0", {});
  link.send("", Message(Type::Hello));
  while (true) {
    auto ev = link.receive(5000);
    if (ev.kind == Link::Event::Kind::Timeout) return;
    if (ev.kind != Link::Event::Kind::Message) continue;
    if (ev.message.type == Type::Stop) return;
    const auto* a = ev.message.find("payload");
    link.send("", withArray(Type::Data, a ? a->count() : 0));
  }
}
}  // namespace

int main(int argc, char** argv) {
  const bool quick = argc > 1 && std::string(argv[1]) == "--quick";
  const std::string ep = "ipc:///tmp/celeris-bench-link-" + std::to_string(getpid()) + ".sock";
  Link router(Link::Kind::Router, ep, "", {});
  const pid_t child = fork();
  if (child == 0) {
    echo(ep);
    _exit(0);
  }
  std::string peer;
  while (peer.empty()) {
    auto ev = router.receive(5000);
    if (ev.kind == Link::Event::Kind::Timeout) {
      std::fprintf(stderr, "bench_link: the child did not connect\n");
      return 1;
    }
    if (ev.kind == Link::Event::Kind::Message) peer = ev.peer;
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
  std::printf("wire::Link between two processes over ipc:// (STEP answered by DATA):\n");
  const int n0 = quick ? 2000 : 20000;
  const double rt0 = trip(0, n0);
  std::printf("  round trip, header only: %.1f us (of which in send() %.1f us)\n", 1e6 * rt0,
              1e6 * in_send / n0);
  trip(131072, 5);
  std::printf("  round trip, 1 MiB each way in frames: %.1f us\n", 1e6 * trip(131072, quick ? 200 : 2000));
  router.send(peer, Message(Type::Stop));
  int status = 0;
  waitpid(child, &status, 0);
  return 0;
}
