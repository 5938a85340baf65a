#include "adapters/src/link.hpp"

#include <poll.h>
#include <pthread.h>
#include <sys/uio.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstring>
#include <vector>

#include "adapters/src/channel.hpp"
#include "core/log.hpp"

namespace celeris::wire {

namespace {
using Clock = std::chrono::steady_clock;

double seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

/// Receive one multipart message; false when none is waiting (never blocks).
bool recvAll(zmq::socket_t& s, std::vector<zmq::message_t>& out) {
  out.clear();
  while (true) {
    zmq::message_t m;
    auto r = s.recv(m, out.empty() ? zmq::recv_flags::dontwait : zmq::recv_flags::none);
    if (!r) return false;
    const bool more = m.more();
    out.push_back(std::move(m));
    if (!more) return true;
  }
}

/// Send frames without blocking; false (and nothing more sent) when the first cannot be queued.
bool sendAll(zmq::socket_t& s, std::vector<zmq::message_t>& frames) {
  for (size_t i = 0; i < frames.size(); ++i) {
    zmq::send_flags f = i + 1 < frames.size() ? zmq::send_flags::sndmore : zmq::send_flags::none;
    auto r = s.send(frames[i], f | zmq::send_flags::dontwait);
    if (!r) return false;
  }
  return true;
}

zmq::message_t str(const std::string& s) { return zmq::message_t(s.data(), s.size()); }

/// writev() that never raises SIGPIPE (a pipe whose reader is gone gives EPIPE instead): unless
/// the process ignores SIGPIPE (`ignored`: the daemon, a Python participant), the signal is
/// blocked in this thread around the call and, if the write raised it, taken back.
ssize_t writeQuiet(int fd, const iovec* iov, int n, bool ignored) {
  ssize_t r;
  if (ignored) {
    do {
      r = ::writev(fd, iov, n);
    } while (r < 0 && errno == EINTR);
    return r;
  }
  sigset_t pipe_set, old;
  sigemptyset(&pipe_set);
  sigaddset(&pipe_set, SIGPIPE);
  pthread_sigmask(SIG_BLOCK, &pipe_set, &old);
  do {
    r = ::writev(fd, iov, n);
  } while (r < 0 && errno == EINTR);
  const int err = errno;
  if (r < 0 && err == EPIPE && !sigismember(&old, SIGPIPE)) {
    const timespec zero{0, 0};
    while (sigtimedwait(&pipe_set, nullptr, &zero) > 0) {
    }
  }
  pthread_sigmask(SIG_SETMASK, &old, nullptr);
  errno = err;
  return r;
}

/// Does the process ignore SIGPIPE?
bool pipeSignalIgnored() {
  struct sigaction sa {};
  return sigaction(SIGPIPE, nullptr, &sa) == 0 && !(sa.sa_flags & SA_SIGINFO) &&
         sa.sa_handler == SIG_IGN;
}
}  // namespace

Link::Link(Kind kind, const std::string& endpoint, const std::string& identity, Options options)
    : kind_(kind),
      interval_(options.heartbeat_interval),
      expiry_(options.heartbeat_interval * options.heartbeat_liveness),
      ctx_(1) {
  std::string bound = endpoint;
  try {
    net_ = zmq::socket_t(ctx_, kind == Kind::Router ? zmq::socket_type::router
                                                    : zmq::socket_type::dealer);
    net_.set(zmq::sockopt::linger, 2000);
    net_.set(zmq::sockopt::sndhwm, 100000);
    net_.set(zmq::sockopt::rcvhwm, 100000);
    if (kind == Kind::Router) {
      net_.set(zmq::sockopt::router_mandatory, 1);
      net_.bind(endpoint);
      bound = net_.get(zmq::sockopt::last_endpoint);
    } else {
      net_.set(zmq::sockopt::routing_id, zmq::buffer(identity));
      net_.connect(endpoint);
    }
  } catch (const zmq::error_t& e) {
    throw CommError(strf("cannot %s the coupling socket %s: %s",
                         kind == Kind::Router ? "bind" : "connect to", endpoint.c_str(), e.what()));
  }
  endpoint_  = bound;
  net_fd_    = net_.get(zmq::sockopt::fd);
  next_beat_ = Clock::now();
  io_        = std::thread(&Link::beat, this);
}

Link::~Link() { close(true); }

void Link::close(bool flush) {
  {
    std::lock_guard<std::mutex> lock(stop_mu_);
    stop_ = true;
  }
  stop_cv_.notify_all();
  if (io_.joinable()) io_.join();
  std::lock_guard<std::mutex> lock(mu_);
  if (closed_) return;
  closed_ = true;
  closeChannels(flush);
  try {
    // with flush the context's teardown delivers what is queued within the linger (2 s)
    if (!flush) net_.set(zmq::sockopt::linger, 0);
    net_.close();
  } catch (const zmq::error_t&) {
  }
}

bool Link::sendNet(const std::string& peer, std::vector<zmq::message_t>& body) {
  if (closed_) return false;
  // a send may process the socket's commands, among them the one that would have signalled its
  // descriptor for an arriving message: the socket is read before the next wait
  net_dirty_ = true;
  std::vector<zmq::message_t> all;
  all.reserve(body.size() + 1);
  if (kind_ == Kind::Router) all.push_back(str(peer));
  for (auto& f : body) all.push_back(std::move(f));
  try {
    return sendAll(net_, all);
  } catch (const zmq::error_t&) {
    return false;  // EHOSTUNREACH: the peer's connection is gone
  }
}

void Link::reportLost(const std::string& peer, const std::string& why) {
  Pending p;
  p.peer = peer;
  p.lost = why;
  pending_.push_back(std::move(p));
  watched_.erase(peer);
}

void Link::drainNet() {
  if (closed_) return;
  std::vector<zmq::message_t> frames;
  try {
    while (recvAll(net_, frames)) {
      std::string peer;
      size_t first = 0;
      if (kind_ == Kind::Router) {
        peer  = frames[0].to_string();
        first = 1;
      }
      auto w = watched_.find(peer);
      if (w != watched_.end()) w->second = Clock::now();
      if (frames.size() == first + 1 && wire::isHeartbeat(frames[first])) continue;
      Pending p;
      p.peer = std::move(peer);
      p.frames.reserve(frames.size() - first);
      for (size_t i = first; i < frames.size(); ++i) p.frames.push_back(std::move(frames[i]));
      pending_.push_back(std::move(p));
    }
    // taken until EAGAIN: from now on a message that arrives signals the socket's descriptor
    net_dirty_ = false;
  } catch (const zmq::error_t&) {
    // the context is being terminated: nothing more will arrive
  }
}

void Link::drain() {
  drainNet();
  for (auto& [peer, c] : channels_) {
    if (c.out_beg < c.out.size() && !flushChannel(c) && watched_.count(peer)) {
      reportLost(peer, "its channel closed (the process exited)");
    }
    readChannel(peer, c);
  }
}

// --- direct channels (docs/protocol.md §8) --------------------------------------------------------
bool Link::writeChannel(Channel& c, const std::vector<zmq::message_t>& frames) {
  if (c.wfd < 0) return false;
  uint8_t pre[channel::kMaxPrefix];
  const size_t pre_bytes = channel::prefixInto(frames, pre);
  iovec iov[channel::kMaxFrames + 1];
  int n = 0;
  size_t total = pre_bytes;
  iov[n++] = {pre, pre_bytes};
  for (const auto& f : frames) {
    iov[n++] = {const_cast<void*>(f.data()), f.size()};
    total += f.size();
  }
  size_t done = 0;
  if (c.out_beg == c.out.size()) {  // nothing queued before it: write now
    const ssize_t r = writeQuiet(c.wfd, iov, n, c.sigpipe_ignored);
    if (r < 0 && errno != EAGAIN) {
      ::close(c.wfd);
      c.wfd = -1;
      c.out.clear();
      c.out_beg = 0;
      return false;
    }
    done = r < 0 ? 0 : static_cast<size_t>(r);
    if (done == total) return true;
  }
  // the pipe is full: queue the rest, written when the pipe has room (send, receive, heartbeats)
  for (int i = 0; i < n; ++i) {
    const auto* b = static_cast<const uint8_t*>(iov[i].iov_base);
    const size_t len = iov[i].iov_len;
    if (done >= len) {
      done -= len;
      continue;
    }
    c.out.insert(c.out.end(), b + done, b + len);
    done = 0;
  }
  return flushChannel(c);
}

bool Link::flushChannel(Channel& c) {
  if (c.wfd < 0) return false;
  while (c.out_beg < c.out.size()) {
    iovec v{c.out.data() + c.out_beg, c.out.size() - c.out_beg};
    const ssize_t r = writeQuiet(c.wfd, &v, 1, c.sigpipe_ignored);
    if (r < 0) {
      if (errno == EAGAIN) return true;
      ::close(c.wfd);
      c.wfd = -1;
      c.out.clear();
      c.out_beg = 0;
      return false;
    }
    c.out_beg += static_cast<size_t>(r);
  }
  c.out.clear();
  c.out_beg = 0;
  return true;
}

void Link::readChannel(const std::string& peer, Channel& c) {
  if (!c.reading || c.rfd < 0) return;
  bool eof = false;
  constexpr size_t kChunk = 64 * 1024;
  while (true) {
    if (c.in.size() - c.in_end < kChunk) {
      if (c.in_beg > 0) {
        std::memmove(c.in.data(), c.in.data() + c.in_beg, c.in_end - c.in_beg);
        c.in_end -= c.in_beg;
        c.in_beg = 0;
      }
      if (c.in.size() - c.in_end < kChunk) c.in.resize(std::max(c.in_end + kChunk, 2 * c.in.size()));
    }
    const size_t room = c.in.size() - c.in_end;
    const ssize_t r   = ::read(c.rfd, c.in.data() + c.in_end, room);
    if (r > 0) {
      c.in_end += static_cast<size_t>(r);
      // a short read took everything there was: no second read for its EAGAIN (what comes
      // later, or the writer's EOF, makes the descriptor readable again for the next poll)
      if (static_cast<size_t>(r) < room) break;
      continue;
    }
    if (r == 0) {
      eof = true;
      break;
    }
    if (errno == EINTR) continue;
    if (errno != EAGAIN) eof = true;
    break;
  }
  if (c.in_end > c.in_beg) {
    auto w = watched_.find(peer);
    if (w != watched_.end()) w->second = Clock::now();  // a message on the channel is a sign of life
  }
  while (c.in_beg < c.in_end) {
    std::vector<zmq::message_t> frames;
    size_t used = 0;
    try {
      used = channel::parse(c.in.data() + c.in_beg, c.in_end - c.in_beg, frames);
    } catch (const ProtocolError& e) {
      // the stream cannot be resynchronised: nothing more is read from it
      Pending p;
      p.peer      = peer;
      p.malformed = strf("bytes on its channel that are no message record (%s)", e.what());
      pending_.push_back(std::move(p));
      c.reading = false;
      c.in_beg = c.in_end = 0;
      ::close(c.rfd);  // the peer's writes fail from now on (EPIPE), nothing piles up
      c.rfd = -1;
      return;
    }
    if (used == 0) break;
    c.in_beg += used;
    if (frames.size() == 1 && wire::isHeartbeat(frames[0])) continue;
    Pending p;
    p.peer    = peer;
    p.frames  = std::move(frames);
    p.channel = true;
    pending_.push_back(std::move(p));
  }
  if (c.in_beg == c.in_end) c.in_beg = c.in_end = 0;
  if (eof) {
    // every writer closed it: the peer exited (or closed its link after its last message)
    c.reading = false;
    ::close(c.rfd);
    c.rfd = -1;
    if (watched_.count(peer)) reportLost(peer, "its channel closed (the process exited)");
  }
}

void Link::closeChannels(bool flush) {
  const auto until = Clock::now() + std::chrono::seconds(2);
  while (flush) {
    std::vector<zmq::pollitem_t> items;
    for (auto& [peer, c] : channels_) {
      if (c.out_beg < c.out.size() && flushChannel(c) && c.out_beg < c.out.size()) {
        items.push_back({nullptr, c.wfd, ZMQ_POLLOUT, 0});
      }
    }
    if (items.empty() || Clock::now() >= until) break;
    try {
      zmq::poll(items.data(), items.size(), std::chrono::milliseconds(20));
    } catch (const zmq::error_t&) {
      break;
    }
  }
  for (auto& [peer, c] : channels_) {
    if (c.rfd >= 0) ::close(c.rfd);
    if (c.wfd >= 0) ::close(c.wfd);
    c.rfd = c.wfd = -1;
  }
  channels_.clear();
}

void Link::attachChannel(const std::string& peer, int read_fd, int write_fd) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = channels_.find(peer);
  if (it != channels_.end()) {
    if (it->second.rfd >= 0) ::close(it->second.rfd);
    if (it->second.wfd >= 0) ::close(it->second.wfd);
  }
  Channel c;
  c.rfd           = read_fd;
  c.wfd           = write_fd;
  c.sigpipe_ignored = pipeSignalIgnored();
  channels_[peer] = std::move(c);
}

bool Link::hasChannel(const std::string& peer) {
  std::lock_guard<std::mutex> lock(mu_);
  return channels_.count(peer) > 0;
}

void Link::duties(Clock::time_point t) {
  if (closed_ || seconds(next_beat_, t) < 0) return;
  std::vector<std::string> gone;
  std::vector<std::string> closed;
  for (auto& [peer, heard] : watched_) {
    if (seconds(heard, t) > expiry_) {
      gone.push_back(peer);
      continue;
    }
    std::vector<zmq::message_t> hb;
    hb.push_back(headerOnly(Type::Heartbeat));
    if (!sendNet(peer, hb) && kind_ == Kind::Router) closed.push_back(peer);
  }
  if (kind_ == Kind::Dealer && watched_.empty()) {
    std::vector<zmq::message_t> hb;  // before WELCOME: heartbeat anyway (harmless)
    hb.push_back(headerOnly(Type::Heartbeat));
    sendNet("", hb);
  }
  for (const auto& g : gone) reportLost(g, strf("silent for %.1f s", expiry_));
  for (const auto& c : closed) {
    // its channel may still hold its last messages (a BYE before it exited): they come first,
    // and its EOF then tells the loss itself
    auto ch = channels_.find(c);
    if (ch != channels_.end()) readChannel(c, ch->second);
    if (watched_.count(c)) reportLost(c, "its connection closed");
  }
  next_beat_ = t + std::chrono::microseconds(static_cast<long>(interval_ * 1e6));
}

void Link::beat() {
  // Wake every interval; when the user thread holds the socket (inside send() or receive()) it
  // does the duties itself, so a busy socket is skipped, never waited for.
  const auto step = std::chrono::microseconds(static_cast<long>(interval_ * 1e6));
  while (true) {
    {
      std::unique_lock<std::mutex> lock(stop_mu_);
      if (stop_cv_.wait_for(lock, step, [this] { return stop_; })) return;
    }
    std::unique_lock<std::mutex> lock(mu_, std::try_to_lock);
    if (!lock.owns_lock()) continue;
    drain();
    duties(Clock::now());
  }
}

void Link::send(const std::string& peer, Message&& message) {
  size_t seg = 0, fr = 0;
  message.bulkBytes(seg, fr);
  std::vector<zmq::message_t> frames = message.encode();
  ++sent_.messages;
  sent_.header_bytes += frames[0].size();
  sent_.frame_bytes += fr;
  sent_.segment_bytes += seg;
  std::lock_guard<std::mutex> lock(mu_);
  auto ch = channels_.find(peer);
  if (ch != channels_.end() && !closed_) {
    // once a peer's channel is in use every message to it but heartbeats goes through it
    // (docs/protocol.md §8): nothing overtakes anything
    ++sent_.channel_messages;
    if (!writeChannel(ch->second, frames) && watched_.count(peer)) {
      reportLost(peer, "its channel closed (the process exited)");
    }
    return;
  }
  const bool ok = sendNet(peer, frames);
  if (!ok && watched_.count(peer)) reportLost(peer, "its connection closed");
}

Message Link::compose(const std::string& peer, Type type) {
  Message m(type);
  auto it = segments_.find(peer);
  if (it != segments_.end() && it->second.out) m.useSegment(it->second.out);
  return m;
}

void Link::attachSegments(const std::string& peer, std::shared_ptr<SegmentWriter> out,
                          std::shared_ptr<SegmentReader> in) {
  segments_[peer] = {std::move(out), std::move(in)};
}

void Link::detachSegments(const std::string& peer) { segments_.erase(peer); }

void Link::watch(const std::string& peer) {
  std::lock_guard<std::mutex> lock(mu_);
  watched_[peer] = Clock::now();
}

void Link::unwatch(const std::string& peer) {
  std::lock_guard<std::mutex> lock(mu_);
  watched_.erase(peer);
}

Link::Event Link::receive(int timeout_ms) {
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  Pending p;
  bool polled = false;  // a timeout of 0 still looks at the descriptors once
  {
    std::unique_lock<std::mutex> lock(mu_);
    // The waits go straight to poll(2) on the socket's descriptor and the channels', and after a
    // wake-up only what poll named is read: a message on a channel costs one read and no call
    // into ZeroMQ (whose code and the syscalls of its first pass ran cold after every coupled
    // step's long wait: docs/protocol.md §8, "Measured"). The socket is read until EAGAIN
    // whenever its descriptor says so or a send may have hidden that (net_dirty_).
    while (true) {
      duties(Clock::now());
      if (net_dirty_) drainNet();
      if (!pending_.empty()) {
        p = std::move(pending_.front());
        pending_.pop_front();
        break;
      }
      const auto t = Clock::now();
      if ((t >= deadline && polled) || closed_) return Event{};
      // wait until the deadline or the next heartbeat, whichever comes first
      const auto until = std::min(deadline, next_beat_);
      const long wait_ms =
          until <= t ? 0
                     : static_cast<long>(
                           std::chrono::duration_cast<std::chrono::microseconds>(until - t).count() /
                           1000) + 1;
      // the socket and every channel together: a message on a channel wakes this thread itself
      poll_fds_.clear();
      poll_chan_.clear();
      poll_fds_.push_back({net_fd_, POLLIN, 0});
      poll_chan_.push_back({nullptr, nullptr});
      for (auto& [peer, c] : channels_) {
        if (c.reading && c.rfd >= 0) {
          poll_fds_.push_back({c.rfd, POLLIN, 0});
          poll_chan_.push_back({&peer, &c});
        }
        if (c.out_beg < c.out.size() && c.wfd >= 0) {
          poll_fds_.push_back({c.wfd, POLLOUT, 0});
          poll_chan_.push_back({&peer, &c});
        }
      }
      const int r = ::poll(poll_fds_.data(), poll_fds_.size(), static_cast<int>(wait_ms));
      polled = true;
      if (r < 0 && errno != EINTR) return Event{};  // as a timeout; the caller decides
      if (r <= 0) continue;                          // timeout (duties, deadline) or EINTR
      for (size_t i = 0; i < poll_fds_.size(); ++i) {
        const short ev = poll_fds_[i].revents;
        if (!ev) continue;
        if (i == 0) {
          net_dirty_ = true;
          continue;
        }
        const std::string& peer = *poll_chan_[i].peer;
        Channel& c              = *poll_chan_[i].channel;
        if (poll_fds_[i].events == POLLOUT) {
          if (!flushChannel(c) && watched_.count(peer)) {
            reportLost(peer, "its channel closed (the process exited)");
          }
        } else {
          readChannel(peer, c);  // POLLIN, or POLLHUP (EOF) / POLLERR
        }
      }
    }
  }
  // decoded on the user thread, outside the lock (the segments are the user thread's)
  Event ev;
  ev.peer = std::move(p.peer);
  if (!p.malformed.empty()) {
    ev.kind  = Event::Kind::Malformed;
    ev.error = p.malformed;
    return ev;
  }
  if (p.frames.empty()) {
    ev.kind  = Event::Kind::PeerLost;
    ev.error = p.lost.empty() ? "lost" : p.lost;
    return ev;
  }
  try {
    const size_t header = p.frames[0].size();
    auto seg   = segments_.find(ev.peer);
    ev.message = Message::decode(std::move(p.frames),
                                 seg != segments_.end() ? seg->second.in.get() : nullptr);
    ev.kind    = Event::Kind::Message;
    size_t seg_b = 0, fr = 0;
    ev.message.bulkBytes(seg_b, fr);
    ++received_.messages;
    if (p.channel) ++received_.channel_messages;
    received_.header_bytes += header;
    received_.frame_bytes += fr;
    received_.segment_bytes += seg_b;
  } catch (const ProtocolError& e) {
    ev.kind  = Event::Kind::Malformed;
    ev.error = e.what();
  }
  return ev;
}

}  // namespace celeris::wire
