#include "adapters/src/channel.hpp"
#include "adapters/src/shm.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>

#include "adapters/src/wire.hpp"
#include "core/error.hpp"
#include "core/log.hpp"

namespace celeris::wire {

namespace channel {
size_t prefixInto(const std::vector<zmq::message_t>& frames, uint8_t* out) {
  CELERIS_VERIFY(frames.size() >= 1 && frames.size() <= kMaxFrames, "1 to kMaxFrames frames");
  std::memcpy(out, kMagic, 4);
  const uint32_t n = static_cast<uint32_t>(frames.size());
  std::memcpy(out + 4, &n, 4);
  for (size_t i = 0; i < frames.size(); ++i) {
    const uint64_t len = frames[i].size();
    std::memcpy(out + 8 + 8 * i, &len, 8);
  }
  return 8 + 8 * frames.size();
}

std::vector<uint8_t> prefix(const std::vector<zmq::message_t>& frames) {
  std::vector<uint8_t> p(kMaxPrefix);
  p.resize(prefixInto(frames, p.data()));
  return p;
}

std::vector<uint8_t> record(const std::vector<zmq::message_t>& frames) {
  std::vector<uint8_t> r = prefix(frames);
  for (const auto& f : frames) {
    const auto* b = static_cast<const uint8_t*>(f.data());
    r.insert(r.end(), b, b + f.size());
  }
  return r;
}

size_t parse(const uint8_t* p, size_t n, std::vector<zmq::message_t>& frames) {
  if (n < 4) {
    if (std::memcmp(p, kMagic, n) != 0) throw ProtocolError("channel record: bad magic");
    return 0;
  }
  if (std::memcmp(p, kMagic, 4) != 0) throw ProtocolError("channel record: bad magic");
  if (n < 8) return 0;
  uint32_t count = 0;
  std::memcpy(&count, p + 4, 4);
  if (count < 1 || count > kMaxFrames) {
    throw ProtocolError(strf("channel record: %u frames (1 to %u)", count, kMaxFrames));
  }
  const size_t head = 8 + 8 * static_cast<size_t>(count);
  if (n < head) return 0;
  uint64_t total = head;
  for (uint32_t i = 0; i < count; ++i) {
    uint64_t len = 0;
    std::memcpy(&len, p + 8 + 8 * i, 8);
    if (len > kMaxFrame) {
      throw ProtocolError(strf("channel record: frame %u of %llu bytes (at most %llu)", i,
                               static_cast<unsigned long long>(len),
                               static_cast<unsigned long long>(kMaxFrame)));
    }
    total += len;
  }
  if (n < total) return 0;
  frames.clear();
  frames.reserve(count);
  size_t at = head;
  for (uint32_t i = 0; i < count; ++i) {
    uint64_t len = 0;
    std::memcpy(&len, p + 8 + 8 * i, 8);
    frames.emplace_back(p + at, static_cast<size_t>(len));
    at += static_cast<size_t>(len);
  }
  return static_cast<size_t>(total);
}
}  // namespace channel

namespace {
unsigned long long inodeOf(int fd) {
  struct stat st {};
  if (fstat(fd, &st) != 0) return 0;
  return static_cast<unsigned long long>(st.st_ino);
}
void closeFd(int& fd) {
  if (fd >= 0) ::close(fd);
  fd = -1;
}
}  // namespace

std::unique_ptr<ChannelOffer> ChannelOffer::create() {
  std::unique_ptr<ChannelOffer> o(new ChannelOffer);
  // non-blocking from the start: a full pipe must never block a writer holding the Link's lock
  if (pipe2(o->up_, O_CLOEXEC | O_NONBLOCK) != 0 || pipe2(o->down_, O_CLOEXEC | O_NONBLOCK) != 0) {
    throw CommError(strf("pipe2: %s", std::strerror(errno)));
  }
  // room for a few STEPs' header frames (and any frames) without the writer waiting; best effort
  for (int fd : {o->up_[1], o->down_[1]}) {
    (void)fcntl(fd, F_SETPIPE_SZ, static_cast<int>(channel::kPipeBytes));
  }
  return o;
}

ChannelOffer::~ChannelOffer() {
  for (int* fd : {&up_[0], &up_[1], &down_[0], &down_[1]}) closeFd(*fd);
}

std::vector<std::pair<std::string, std::string>> ChannelOffer::helloKeys() const {
  // the daemon opens the read end of up and the write end of down; either descriptor of a pipe
  // names it (/proc/<pid>/fd/<fd> of a pipe opens the pipe, the mode choosing the end)
  return {{"chan_up_fd", std::to_string(up_[0])},
          {"chan_up_ino", std::to_string(inodeOf(up_[0]))},
          {"chan_down_fd", std::to_string(down_[1])},
          {"chan_down_ino", std::to_string(inodeOf(down_[1]))}};
}

void ChannelOffer::take(int& read_fd, int& write_fd) {
  read_fd  = down_[0];
  write_fd = up_[1];
  down_[0] = up_[1] = -1;
  closeFd(up_[0]);
  closeFd(down_[1]);
}

bool channelOffered(const std::map<std::string, std::string>& hello) {
  return hello.count("chan_up_fd") && hello.count("chan_down_fd");
}

void openChannel(const std::map<std::string, std::string>& hello, int& read_fd, int& write_fd) {
  auto get = [&](const char* k) {
    auto it = hello.find(k);
    return it == hello.end() ? std::string() : it->second;
  };
  const long pid = std::atol(get("pid").c_str());
  auto open1 = [&](const char* fd_key, const char* ino_key, int mode) {
    const std::string fd_text = get(fd_key), ino_text = get(ino_key);
    char* end       = nullptr;
    const long fd   = std::strtol(fd_text.c_str(), &end, 10);
    if (pid <= 0 || fd_text.empty() || *end != '\0' || fd < 0 || ino_text.empty()) {
      throw CommError(strf("bad channel announcement (pid '%s', %s '%s', %s '%s')",
                           get("pid").c_str(), fd_key, fd_text.c_str(), ino_key, ino_text.c_str()));
    }
    std::string path;
    struct stat st {};
    // O_NONBLOCK: opening a pipe's end never waits for the other side
    const int f = openPeerFd(pid, fd, mode | O_NONBLOCK, path, st);
    if (!S_ISFIFO(st.st_mode) ||
        std::to_string(static_cast<unsigned long long>(st.st_ino)) != ino_text) {
      ::close(f);
      throw CommError(strf("%s is not the announced pipe (inode %s)", path.c_str(),
                           ino_text.c_str()));
    }
    return f;
  };
  read_fd = open1("chan_up_fd", "chan_up_ino", O_RDONLY);
  try {
    write_fd = open1("chan_down_fd", "chan_down_ino", O_WRONLY);
  } catch (...) {
    ::close(read_fd);
    read_fd = -1;
    throw;
  }
}

}  // namespace celeris::wire
