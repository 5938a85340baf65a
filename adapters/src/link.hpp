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
#include <poll.h>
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
  /// From now on every message to and from `peer` but heartbeats goes through the direct
  /// channel (docs/protocol.md §8): `read_fd` carries the peer's messages, `write_fd` ours
  /// (both O_NONBLOCK; the Link owns and closes them). Call after the last message to `peer`
  /// that must go by ZeroMQ (WELCOME) was sent.
  void attachChannel(const std::string& peer, int read_fd, int write_fd);
  bool hasChannel(const std::string& peer);

  /// What passed through send() and receive() (STEP/DATA and all): messages, header-frame
  /// bytes, array bytes in frames and in shared segments.
  struct Traffic {
    uint64_t messages = 0, header_bytes = 0, frame_bytes = 0, segment_bytes = 0;
    uint64_t channel_messages = 0;  ///< of `messages`, through a direct channel
  };
  const Traffic& sent() const { return sent_; }
  const Traffic& received() const { return received_; }
  /// The next event, waiting at most `timeout_ms` (Kind::Timeout when nothing came; 0: no wait,
  /// but one look at the socket and the channels).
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
    std::vector<zmq::message_t> frames;  ///< empty for a lost peer or malformed bytes
    std::string lost;                    ///< how the peer was lost
    std::string malformed;               ///< what was wrong with the bytes on its channel
    bool channel = false;                ///< came through the peer's channel
  };
  /// A direct channel (docs/protocol.md §8), with mu_ held.
  struct Channel {
    int rfd = -1, wfd = -1;
    std::vector<uint8_t> in;  ///< bytes read, [in_beg, in_end) not parsed yet
    size_t in_beg = 0, in_end = 0;
    std::vector<uint8_t> out;  ///< bytes not written yet, from out_beg
    size_t out_beg = 0;
    bool reading = true;  ///< false after EOF or malformed bytes (the stream cannot resync)
    /// the process ignored SIGPIPE when the channel was attached: writes need no signal mask
    bool sigpipe_ignored = false;
  };
  void readChannel(const std::string& peer, Channel& c);
  bool writeChannel(Channel& c, const std::vector<zmq::message_t>& frames);
  bool flushChannel(Channel& c);
  void closeChannels(bool flush);
  void beat();  ///< the heartbeat thread
  // with mu_ held:
  void drain();                      ///< everything on the socket and the channels into pending_
  void drainNet();                   ///< everything on the socket into pending_ (until EAGAIN)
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
  int net_fd_ = -1;  ///< ZMQ_FD: readable when the socket has commands (messages) to process
  /// The socket may hold messages its descriptor does not announce (a send processed the
  /// command that would have signalled it): read it (until EAGAIN) before waiting on the fd.
  bool net_dirty_ = true;
  struct PollChannel {
    const std::string* peer;
    Channel* channel;
  };
  std::vector<pollfd> poll_fds_;         ///< receive()'s poll set: the socket, then channels
  std::vector<PollChannel> poll_chan_;   ///< the channel of each poll_fds_ entry
  std::deque<Pending> pending_;
  std::map<std::string, Clock::time_point> watched_;  ///< peer -> last heard
  std::map<std::string, Channel> channels_;           ///< by peer
  Clock::time_point next_beat_;
  bool closed_ = false;
  std::mutex stop_mu_;  ///< the heartbeat thread's sleep
  std::condition_variable stop_cv_;
  bool stop_ = false;
  std::string endpoint_;
  std::thread io_;
};

}  // namespace celeris::wire
