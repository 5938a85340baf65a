// A ZeroMQ socket run by its own I/O thread, with heartbeats (zguide "Paranoid Pirate"): the
// daemon's ROUTER and each participant rank's DEALER. The I/O thread sends a HEARTBEAT to every
// watched peer each interval, swallows the heartbeats it receives, and reports a watched peer that
// has been silent for interval x liveness (or whose connection closed) as lost. Everything else
// passes between the network and the user thread by pointer, through an inproc pair.
#pragma once

#include <atomic>
#include <future>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <zmq.hpp>

#include "adapters/src/wire.hpp"

namespace celeris::wire {

class Link {
public:
  enum class Kind { Router, Dealer };
  struct Options {
    double heartbeat_interval = 0.25;  ///< s
    int heartbeat_liveness    = 8;     ///< silent intervals before a watched peer is lost
  };

  struct Event {
    enum class Kind { Timeout, Message, Malformed, PeerLost };
    Kind kind = Kind::Timeout;
    std::string peer;   ///< routing identity ("euler:0"); empty on a DEALER
    Message message;    ///< Kind::Message
    std::string error;  ///< Kind::Malformed: what is wrong; Kind::PeerLost: how it was lost
  };

  /// Router: bind `endpoint`. Dealer: connect to it with routing identity `identity`.
  /// Throws CommError when the socket cannot be bound or connected.
  Link(Kind kind, const std::string& endpoint, const std::string& identity, Options options);
  ~Link();
  Link(const Link&)            = delete;
  Link& operator=(const Link&) = delete;

  /// Send a message to `peer` (a routing identity; ignored on a DEALER). Never blocks.
  void send(const std::string& peer, Message&& message);
  /// A message to `peer` whose arrays go into the shared segment set up with it, if any
  /// (docs/protocol.md §7; STEP and DATA). Build it on this (the user's) thread, then send().
  Message compose(const std::string& peer, Type type);
  /// Bulk arrays to `peer` through `out`, from it through `in` (either may be null).
  void attachSegments(const std::string& peer, std::shared_ptr<SegmentWriter> out,
                      std::shared_ptr<SegmentReader> in);
  void detachSegments(const std::string& peer);

  /// What passed through send() and receive() (STEP/DATA and all): messages, header-frame
  /// bytes, array bytes in frames and in shared segments.
  struct Traffic {
    uint64_t messages = 0, header_bytes = 0, frame_bytes = 0, segment_bytes = 0;
  };
  const Traffic& sent() const { return sent_; }
  const Traffic& received() const { return received_; }
  /// The next event, waiting at most `timeout_ms` (Kind::Timeout when nothing came).
  Event receive(int timeout_ms);
  /// Start heartbeating and checking the liveness of `peer` (DEALER: the daemon, peer "").
  void watch(const std::string& peer);
  void unwatch(const std::string& peer);
  /// Stop the I/O thread; with flush, wait up to 2 s for queued messages to go out, else drop
  /// them (the peer is gone). The destructor flushes.
  void close(bool flush);
  /// The endpoint actually bound (tcp port 0 resolved).
  const std::string& endpoint() const { return endpoint_; }

private:
  void run(Kind kind, std::string endpoint, std::string identity, Options options,
           std::shared_ptr<std::promise<std::string>> ready);
  void control(const std::string& verb, const std::string& peer);

  struct Segments {
    std::shared_ptr<SegmentWriter> out;
    std::shared_ptr<SegmentReader> in;
  };
  std::map<std::string, Segments> segments_;  ///< by peer; the user thread's only
  Traffic sent_, received_;
  zmq::context_t ctx_;
  zmq::socket_t user_;
  std::string inproc_;
  std::string endpoint_;
  std::thread io_;
};

}  // namespace celeris::wire
