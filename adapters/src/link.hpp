// A ZeroMQ socket with heartbeats (zguide "Paranoid Pirate"): the daemon's ROUTER and each
// participant rank's DEALER. The user thread sends and receives on the socket itself (no hand-off
// to another thread on the data path); whoever holds the socket — the user thread inside send()
// or receive(), else a heartbeat thread that wakes every interval — sends a HEARTBEAT to every
// watched peer each interval, swallows the heartbeats it receives, and reports a watched peer
// that has been silent for interval x liveness (or whose connection closed) as lost. Messages
// that arrive while the user thread computes are taken off the socket by the heartbeat thread
// (it must see the heartbeats behind them) and queued, by pointer, for the next receive().
#pragma once

#include <chrono>
#include <condition_variable>
#include <deque>
#include <map>
#include <mutex>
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
  using Clock = std::chrono::steady_clock;
  /// What came off the socket before the user asked for it: a message's frames, or a peer lost.
  struct Pending {
    std::string peer;
    std::vector<zmq::message_t> frames;  ///< empty for a lost peer
    std::string lost;                    ///< how the peer was lost
  };
  void beat();  ///< the heartbeat thread
  // with mu_ held:
  void drain();                      ///< everything waiting on the socket into pending_
  void duties(Clock::time_point t);  ///< heartbeats and liveness, when due
  bool sendNet(const std::string& peer, std::vector<zmq::message_t>& body);
  void reportLost(const std::string& peer, const std::string& why);

  struct Segments {
    std::shared_ptr<SegmentWriter> out;
    std::shared_ptr<SegmentReader> in;
  };
  std::map<std::string, Segments> segments_;  ///< by peer; the user thread's only
  Traffic sent_, received_;
  Kind kind_;
  double interval_ = 0.25, expiry_ = 2.0;  ///< s
  zmq::context_t ctx_;
  std::mutex mu_;  ///< the socket and the state below; held by one thread at a time
  zmq::socket_t net_;
  std::deque<Pending> pending_;
  std::map<std::string, Clock::time_point> watched_;  ///< peer -> last heard
  Clock::time_point next_beat_;
  bool closed_ = false;
  std::mutex stop_mu_;  ///< the heartbeat thread's sleep
  std::condition_variable stop_cv_;
  bool stop_ = false;
  std::string endpoint_;
  std::thread io_;
};

}  // namespace celeris::wire
