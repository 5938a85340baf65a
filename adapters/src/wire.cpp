#include "adapters/src/wire.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <sstream>

#include "core/log.hpp"

namespace celeris::wire {

namespace {
constexpr char kMagic[4] = {'C', 'L', 'R', 'S'};
constexpr char kRegionMagic[4] = {'C', 'L', 'S', 'R'};
constexpr size_t kSegmentBlockBytes = 32;  // seq, region offset, region bytes, n, 0
constexpr size_t kSegmentEntryBytes = 16;  // per array: offset (or all ones), bytes

template <typename T>
T load(const uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}
template <typename T>
void store(uint8_t* p, T v) {
  std::memcpy(p, &v, sizeof(T));
}

bool validName(const char* name, size_t max) {
  size_t n = 0;
  while (n < max && name[n] != '\0') {
    const char c = name[n];
    if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_')) return false;
    ++n;
  }
  return n > 0 && n < max;
}

/// Recycled buffers for large array frames. An array's frame is handed to ZeroMQ, which frees it
/// from its I/O thread once sent. The same sizes recur every coupled step, and handing them back
/// to malloc let it return the memory to the kernel: the body's DATA (2 MB) was page-faulted in
/// afresh every step (340 faults, about 1 ms of the participant's time per step at 20k nodes).
/// The pool keeps up to kSlots buffers (kMaxBytes in all) for reuse; thread-safe; never
/// destroyed (ZeroMQ may free frames while the process exits).
class BufferPool {
public:
  static constexpr size_t kMinBytes = 64 * 1024;  // smaller arrays: plain malloc
  static constexpr size_t kSlots    = 64;
  static constexpr size_t kMaxBytes = size_t(128) << 20;

  static BufferPool& instance() {
    static BufferPool* pool = new BufferPool;
    return *pool;
  }
  /// A 64-byte aligned buffer of `cap` bytes (a multiple of 64).
  void* get(size_t cap) {
    if (cap >= kMinBytes) {
      std::lock_guard<std::mutex> lock(mutex_);
      for (size_t i = 0; i < kSlots; ++i) {
        if (slot_[i].ptr && slot_[i].cap == cap) {
          void* p = slot_[i].ptr;
          slot_[i].ptr = nullptr;
          held_ -= cap;
          return p;
        }
      }
    }
    return std::aligned_alloc(64, cap);
  }
  void put(void* p, size_t cap) noexcept {
    if (cap >= kMinBytes) {
      std::lock_guard<std::mutex> lock(mutex_);
      if (held_ + cap <= kMaxBytes) {
        for (size_t i = 0; i < kSlots; ++i) {
          if (!slot_[i].ptr) {
            slot_[i] = {p, cap};
            held_ += cap;
            return;
          }
        }
      }
    }
    std::free(p);
  }

private:
  struct Slot {
    void* ptr  = nullptr;
    size_t cap = 0;
  };
  std::mutex mutex_;
  Slot slot_[kSlots];
  size_t held_ = 0;
};

std::string shapeString(const std::vector<uint64_t>& s) {
  std::string out = "(";
  for (size_t i = 0; i < s.size(); ++i) {
    out += (s[i] == 0 ? std::string("any") : std::to_string(s[i]));
    if (i + 1 < s.size()) out += ", ";
  }
  return out + ")";
}
}  // namespace

const char* typeName(Type t) {
  switch (t) {
    case Type::Hello: return "HELLO";
    case Type::Welcome: return "WELCOME";
    case Type::Mesh: return "MESH";
    case Type::Data: return "DATA";
    case Type::Step: return "STEP";
    case Type::Stop: return "STOP";
    case Type::Heartbeat: return "HEARTBEAT";
    case Type::Error: return "ERROR";
    case Type::Bye: return "BYE";
  }
  return "?";
}

size_t itemSize(DType d) {
  switch (d) {
    case DType::F64: return 8;
    case DType::I64: return 8;
    case DType::I32: return 4;
    case DType::U8: return 1;
  }
  return 0;
}

const char* dtypeName(DType d) {
  switch (d) {
    case DType::F64: return "float64";
    case DType::I64: return "int64";
    case DType::I32: return "int32";
    case DType::U8: return "uint8";
  }
  return "?";
}

std::string ArrayView::shapeText() const {
  std::vector<uint64_t> s(shape.begin(), shape.begin() + ndim);
  return shapeString(s);
}

void* Message::addRaw(const std::string& name, DType dtype, std::vector<uint64_t> shape) {
  CELERIS_VERIFY(!shape.empty() && shape.size() <= 3, "1 to 3 dimensions");
  CELERIS_VERIFY(name.size() < kNameBytes && validName(name.c_str(), kNameBytes), "array name");
  CELERIS_VERIFY(arrays_.size() < kMaxArrays, "too many arrays");
  ArrayView a;
  a.name  = name;
  a.dtype = dtype;
  a.ndim  = static_cast<int>(shape.size());
  for (size_t i = 0; i < shape.size(); ++i) a.shape[i] = shape[i];
  a.bytes = a.count() * itemSize(dtype);
  if (writer_) {
    // straight into the shared segment when it fits (64-byte aligned, like the frames)
    const size_t span = ((a.bytes + Segment::kAlign - 1) / Segment::kAlign) * Segment::kAlign;
    place_.wanted += span;
    if (place_.cur + span <= place_.limit) {
      a.data = writer_->segment().base() + place_.cur;
      seg_offset_.push_back(place_.cur);
      place_.cur += span;
      arrays_.push_back(a);
      return const_cast<void*>(a.data);
    }
    seg_offset_.push_back(kInFrame);
  }
  // A heap buffer of our own: its address survives moves of the frame (small zmq messages keep
  // their bytes inline), and ZeroMQ frees it once sent.
  // (recycled through BufferPool: the same sizes recur every step)
  const size_t cap = ((std::max<size_t>(a.bytes, 1) + 63) / 64) * 64;
  void* buf = BufferPool::instance().get(cap);
  CELERIS_VERIFY(buf != nullptr, "out of memory for a message array");
  frames_.emplace_back(
      buf, a.bytes,
      [](void* data, void* hint) {
        BufferPool::instance().put(data, reinterpret_cast<uintptr_t>(hint));
      },
      reinterpret_cast<void*>(static_cast<uintptr_t>(cap)));
  a.data = buf;
  arrays_.push_back(a);
  return buf;
}

void Message::add(const std::string& name, DType dtype, std::vector<uint64_t> shape,
                  const void* src) {
  void* dst = addRaw(name, dtype, std::move(shape));
  if (arrays_.back().bytes) std::memcpy(dst, src, arrays_.back().bytes);
}

Message& Message::operator=(Message&& other) noexcept {
  if (this != &other) {
    if (writer_) writer_->abandon(place_);
    type       = other.type;
    flags      = other.flags;
    step       = other.step;
    time       = other.time;
    dt         = other.dt;
    text       = std::move(other.text);
    arrays_    = std::move(other.arrays_);
    frames_    = std::move(other.frames_);
    writer_    = std::move(other.writer_);
    place_     = other.place_;
    seg_offset_ = std::move(other.seg_offset_);
    hold_      = std::move(other.hold_);
    other.writer_.reset();
  }
  return *this;
}

Message::~Message() {
  if (writer_) writer_->abandon(place_);
}

bool Message::useSegment(std::shared_ptr<SegmentWriter> writer) {
  CELERIS_VERIFY(arrays_.empty() && !writer_, "useSegment() before the first array");
  if (!writer || !writer->begin(place_)) return false;
  writer_ = std::move(writer);
  return true;
}

size_t Message::segmentArrays() const {
  if (hold_) return arrays_.size() - frames_.size();
  size_t n = 0;
  for (uint64_t o : seg_offset_) n += o != kInFrame;
  return n;
}

void Message::bulkBytes(size_t& in_segment, size_t& in_frames) const {
  in_segment = in_frames = 0;
  for (size_t i = 0; i < arrays_.size(); ++i) {
    bool seg = false;
    if (hold_) {
      seg = true;
      for (const auto& f : frames_) seg = seg && f.data() != arrays_[i].data;
    } else {
      seg = i < seg_offset_.size() && seg_offset_[i] != kInFrame;
    }
    (seg ? in_segment : in_frames) += arrays_[i].bytes;
  }
}

std::vector<zmq::message_t> Message::encode() {
  CELERIS_VERIFY(text.size() <= kMaxText, "text too long");
  const size_t n    = arrays_.size();
  const size_t seg_bytes = writer_ ? kSegmentBlockBytes + kSegmentEntryBytes * n : 0;
  const size_t size = kHeaderBytes + kDescriptorBytes * n + text.size() + seg_bytes;
  zmq::message_t header(size);
  auto* p = static_cast<uint8_t*>(header.data());
  std::memset(p, 0, size);
  std::memcpy(p, kMagic, 4);
  store<uint16_t>(p + 4, kVersion);
  store<uint16_t>(p + 6, static_cast<uint16_t>(type));
  store<uint32_t>(p + 8, flags);
  store<uint32_t>(p + 12, static_cast<uint32_t>(n));
  store<int64_t>(p + 16, step);
  store<double>(p + 24, time);
  store<double>(p + 32, dt);
  store<uint32_t>(p + 40, static_cast<uint32_t>(text.size()));
  for (size_t i = 0; i < n; ++i) {
    uint8_t* d = p + kHeaderBytes + kDescriptorBytes * i;
    std::memcpy(d, arrays_[i].name.data(), arrays_[i].name.size());
    d[32] = static_cast<uint8_t>(arrays_[i].dtype);
    d[33] = static_cast<uint8_t>(arrays_[i].ndim);
    for (int k = 0; k < 3; ++k) store<uint64_t>(d + 40 + 8 * k, arrays_[i].shape[k]);
  }
  if (!text.empty()) std::memcpy(p + kHeaderBytes + kDescriptorBytes * n, text.data(), text.size());
  if (writer_) {
    // the segment block after the text, and the region's header in the segment (written before
    // the header frame leaves: the receiver checks one against the other)
    store<uint32_t>(p + 44, static_cast<uint32_t>(seg_bytes));
    uint8_t* b = p + kHeaderBytes + kDescriptorBytes * n + text.size();
    const size_t region = place_.cur - place_.offset;
    store<uint64_t>(b, place_.seq);
    store<uint64_t>(b + 8, place_.offset);
    store<uint64_t>(b + 16, region);
    store<uint32_t>(b + 24, static_cast<uint32_t>(n));
    for (size_t i = 0; i < n; ++i) {
      store<uint64_t>(b + kSegmentBlockBytes + kSegmentEntryBytes * i, seg_offset_[i]);
      store<uint64_t>(b + kSegmentBlockBytes + kSegmentEntryBytes * i + 8,
                      seg_offset_[i] == kInFrame ? 0 : arrays_[i].bytes);
    }
    uint8_t* r = writer_->segment().base() + place_.offset;
    std::memcpy(r, kRegionMagic, 4);
    store<uint16_t>(r + 4, static_cast<uint16_t>(type));
    store<uint64_t>(r + 8, place_.seq);
    store<int64_t>(r + 16, step);
    store<uint64_t>(r + 24, region);
    std::atomic_thread_fence(std::memory_order_release);
    writer_->commit(place_);
    writer_.reset();
    seg_offset_.clear();
  }
  std::vector<zmq::message_t> out;
  out.reserve(n + 1);
  out.push_back(std::move(header));
  for (auto& f : frames_) out.push_back(std::move(f));
  frames_.clear();
  arrays_.clear();
  return out;
}

Message Message::decode(std::vector<zmq::message_t>&& frames, SegmentReader* in) {
  if (frames.empty()) throw ProtocolError("empty message");
  const zmq::message_t& h = frames[0];
  const auto* p = static_cast<const uint8_t*>(h.data());
  if (h.size() < kHeaderBytes) {
    throw ProtocolError(strf("header frame of %zu bytes is shorter than the %zu-byte header: "
                             "not a Celeris message",
                             h.size(), kHeaderBytes));
  }
  if (std::memcmp(p, kMagic, 4) != 0) {
    throw ProtocolError("header does not start with the magic bytes 'CLRS': not a Celeris message");
  }
  const auto version = load<uint16_t>(p + 4);
  if (version != kVersion) {
    throw ProtocolError(strf("protocol version %u is not supported (this side speaks %u); "
                             "rebuild the participant against the same Celeris",
                             version, kVersion));
  }
  const auto type_raw = load<uint16_t>(p + 6);
  if (type_raw < 1 || type_raw > static_cast<uint16_t>(Type::Bye)) {
    throw ProtocolError(strf("unknown message type %u", type_raw));
  }
  Message m;
  m.type      = static_cast<Type>(type_raw);
  m.flags     = load<uint32_t>(p + 8);
  const auto n = load<uint32_t>(p + 12);
  m.step      = load<int64_t>(p + 16);
  m.time      = load<double>(p + 24);
  m.dt        = load<double>(p + 32);
  const auto text_bytes = load<uint32_t>(p + 40);
  const auto seg_bytes  = load<uint32_t>(p + 44);
  if (n > kMaxArrays) throw ProtocolError(strf("%u arrays: at most %u allowed", n, kMaxArrays));
  if (text_bytes > kMaxText) throw ProtocolError(strf("text of %u bytes is too long", text_bytes));
  if (seg_bytes != 0 && seg_bytes != kSegmentBlockBytes + kSegmentEntryBytes * n) {
    throw ProtocolError(strf("%s: segment block of %u bytes, but %u arrays need %zu",
                             typeName(m.type), seg_bytes, n,
                             kSegmentBlockBytes + kSegmentEntryBytes * n));
  }
  const size_t expect = kHeaderBytes + kDescriptorBytes * n + text_bytes + seg_bytes;
  if (h.size() != expect) {
    throw ProtocolError(strf("header frame is %zu bytes but %u descriptors, %u bytes of text and "
                             "a segment block of %u need %zu",
                             h.size(), n, text_bytes, seg_bytes, expect));
  }
  // arrays in the shared segment (docs/protocol.md §7): every offset checked before it is read
  const uint8_t* sb = p + kHeaderBytes + kDescriptorBytes * n + text_bytes;
  uint64_t region_lo = 0, region_hi = 0;
  size_t in_frames = n;
  if (seg_bytes) {
    if (!in) {
      throw ProtocolError(strf("%s has arrays in a shared-memory segment, but no segment was set "
                               "up with this peer",
                               typeName(m.type)));
    }
    const auto seq = load<uint64_t>(sb);
    region_lo      = load<uint64_t>(sb + 8);
    const auto region = load<uint64_t>(sb + 16);
    if (load<uint32_t>(sb + 24) != n) {
      throw ProtocolError(strf("%s: the segment block lists %u arrays, the header %u",
                               typeName(m.type), load<uint32_t>(sb + 24), n));
    }
    if (seq <= in->last_seq) {
      throw ProtocolError(strf("%s: segment sequence number %llu is not past the last one read "
                               "(%llu): a stale segment region",
                               typeName(m.type), static_cast<unsigned long long>(seq),
                               static_cast<unsigned long long>(in->last_seq)));
    }
    if (region_lo < Segment::kHeaderBytes || region_lo % Segment::kAlign != 0 ||
        region < Segment::kRegionHeader || region > Segment::kReserve ||
        region_lo > Segment::kReserve - region ||
        region_lo + region > in->seg->size(region_lo + region)) {
      throw ProtocolError(strf("%s: segment region at offset %llu of %llu bytes is not inside the "
                               "segment (%zu bytes)",
                               typeName(m.type), static_cast<unsigned long long>(region_lo),
                               static_cast<unsigned long long>(region), in->seg->size()));
    }
    region_hi = region_lo + region;
    std::atomic_thread_fence(std::memory_order_acquire);
    const uint8_t* r = in->seg->base() + region_lo;
    if (std::memcmp(r, kRegionMagic, 4) != 0 || load<uint16_t>(r + 4) != type_raw ||
        load<uint64_t>(r + 8) != seq || load<int64_t>(r + 16) != m.step ||
        load<uint64_t>(r + 24) != region) {
      throw ProtocolError(strf("%s step %lld: the segment region at offset %llu does not belong "
                               "to this message (its header says type %u, sequence %llu, step "
                               "%lld): a stale or foreign segment",
                               typeName(m.type), static_cast<long long>(m.step),
                               static_cast<unsigned long long>(region_lo), load<uint16_t>(r + 4),
                               static_cast<unsigned long long>(load<uint64_t>(r + 8)),
                               static_cast<long long>(load<int64_t>(r + 16))));
    }
    in_frames = 0;
    for (uint32_t i = 0; i < n; ++i) {
      in_frames += load<uint64_t>(sb + kSegmentBlockBytes + kSegmentEntryBytes * i) == kInFrame;
    }
    in->last_seq = seq;
    m.hold_      = std::make_shared<SegmentHold>();
    m.hold_->seg = in->seg;
    m.hold_->seq = seq;
  }
  if (frames.size() != 1 + in_frames) {
    throw ProtocolError(strf("%s announces %zu array frames but %zu followed", typeName(m.type),
                             in_frames, frames.size() - 1));
  }
  m.frames_.reserve(in_frames);  // no reallocation: small frames keep their bytes inline
  m.arrays_.reserve(n);
  if (!std::isfinite(m.time) || !std::isfinite(m.dt)) {
    throw ProtocolError(strf("%s header: time or dt is not finite", typeName(m.type)));
  }
  m.text.assign(reinterpret_cast<const char*>(p + kHeaderBytes + kDescriptorBytes * n),
                text_bytes);
  for (char c : m.text) {
    if (c == '\0') throw ProtocolError("text contains a NUL byte");
  }
  for (uint32_t i = 0; i < n; ++i) {
    const uint8_t* d = p + kHeaderBytes + kDescriptorBytes * i;
    char name[kNameBytes];
    std::memcpy(name, d, kNameBytes);
    if (!validName(name, kNameBytes)) {
      throw ProtocolError(strf("array %u: name is not 1-31 characters of [a-z0-9_]", i));
    }
    ArrayView a;
    a.name = name;
    const uint8_t dt = d[32];
    if (dt < 1 || dt > 4) throw ProtocolError(strf("array '%s': unknown dtype %u", name, dt));
    a.dtype = static_cast<DType>(dt);
    a.ndim  = d[33];
    if (a.ndim < 1 || a.ndim > 3) {
      throw ProtocolError(strf("array '%s': %d dimensions (1 to 3 allowed)", name, a.ndim));
    }
    uint64_t count = 1;
    for (int k = 0; k < 3; ++k) {
      a.shape[k] = load<uint64_t>(d + 40 + 8 * k);
      if (k >= a.ndim && a.shape[k] != 1) {
        throw ProtocolError(strf("array '%s': unused extent %d is not 1", name, k));
      }
      if (a.shape[k] > (uint64_t(1) << 40)) {
        throw ProtocolError(strf("array '%s': extent %d is absurd", name, k));
      }
      count *= a.shape[k];
      if (count > (uint64_t(1) << 40)) throw ProtocolError(strf("array '%s' is too large", name));
    }
    a.bytes = static_cast<size_t>(count) * itemSize(a.dtype);
    const uint64_t off =
        seg_bytes ? load<uint64_t>(sb + kSegmentBlockBytes + kSegmentEntryBytes * i) : kInFrame;
    if (off != kInFrame) {
      const auto bytes = load<uint64_t>(sb + kSegmentBlockBytes + kSegmentEntryBytes * i + 8);
      if (bytes != a.bytes) {
        throw ProtocolError(strf("array '%s' %s of %s needs %zu bytes but its segment entry "
                                 "says %llu",
                                 name, a.shapeText().c_str(), dtypeName(a.dtype), a.bytes,
                                 static_cast<unsigned long long>(bytes)));
      }
      if (off < region_lo + Segment::kRegionHeader || off > region_hi || bytes > region_hi - off) {
        throw ProtocolError(strf("array '%s': segment offset %llu + %llu bytes is outside its "
                                 "message's region [%llu, %llu) of the segment",
                                 name, static_cast<unsigned long long>(off),
                                 static_cast<unsigned long long>(bytes),
                                 static_cast<unsigned long long>(region_lo + Segment::kRegionHeader),
                                 static_cast<unsigned long long>(region_hi)));
      }
      a.data = in->seg->base() + off;
    } else {
      const size_t f = 1 + m.frames_.size();
      if (frames[f].size() != a.bytes) {
        throw ProtocolError(strf("array '%s' %s of %s needs %zu bytes but its frame has %zu", name,
                                 a.shapeText().c_str(), dtypeName(a.dtype), a.bytes,
                                 frames[f].size()));
      }
      m.frames_.push_back(std::move(frames[f]));
      a.data = m.frames_.back().data();
    }
    for (const auto& other : m.arrays_) {
      if (other.name == a.name) throw ProtocolError(strf("array '%s' appears twice", name));
    }
    m.arrays_.push_back(a);
  }
  return m;
}

const ArrayView* Message::find(std::string_view name) const {
  for (const auto& a : arrays_) {
    if (a.name == name) return &a;
  }
  return nullptr;
}

const ArrayView& Message::require(std::string_view name, DType dtype,
                                  const std::vector<uint64_t>& shape) const {
  const ArrayView* a = find(name);
  if (!a) {
    throw ProtocolError(strf("%s step %lld: array '%.*s' is missing", typeName(type),
                             static_cast<long long>(step), static_cast<int>(name.size()),
                             name.data()));
  }
  bool ok = a->dtype == dtype && a->ndim == static_cast<int>(shape.size());
  for (size_t k = 0; ok && k < shape.size(); ++k) {
    if (shape[k] != 0 && a->shape[k] != shape[k]) ok = false;
  }
  if (!ok) {
    throw ProtocolError(strf("%s step %lld: array '%s' is %s %s, expected %s %s", typeName(type),
                             static_cast<long long>(step), a->name.c_str(), dtypeName(a->dtype),
                             a->shapeText().c_str(), dtypeName(dtype), shapeString(shape).c_str()));
  }
  return *a;
}

bool allFinite(const double* v, size_t n) noexcept {
  // A double is NaN or infinite when its exponent bits are all ones: one integer test per value,
  // or-reduced without branches, which the compiler vectorises (the check runs over every
  // array of every message: megabytes per coupled step).
  constexpr uint64_t kExponent = 0x7ff0000000000000ull;
  uint64_t bad = 0;
  for (size_t i = 0; i < n; ++i) {
    uint64_t bits;
    std::memcpy(&bits, v + i, sizeof bits);
    // all ones or zero: the vector compare's own mask, or-ed as it is
    bad |= (bits & kExponent) == kExponent ? ~uint64_t(0) : uint64_t(0);
  }
  return bad == 0;
}

bool allInUnit(const double* v, size_t n) noexcept {
  // comparisons, and-reduced without branches (vectorised); NaN compares false
  uint64_t bad = 0;
  for (size_t i = 0; i < n; ++i) bad |= (v[i] >= 0.0) & (v[i] <= 1.0) ? uint64_t(0) : ~uint64_t(0);
  return bad == 0;
}

namespace {
/// Copy n values, testing each with `good` (branch-free, or-reduced per block of 512 so that the
/// loop vectorises, the block's flag looked at once): n, or the first bad index (found again
/// only on failure).
template <class Good>
size_t copyTested(const double* src, double* dst, size_t n, Good good) noexcept {
  constexpr size_t kBlock = 512;
  for (size_t b = 0; b < n; b += kBlock) {
    const size_t e = std::min(n, b + kBlock);
    uint64_t bad = 0;
    for (size_t i = b; i < e; ++i) {
      const double v = src[i];
      dst[i] = v;
      bad |= good(v) ? uint64_t(0) : ~uint64_t(0);
    }
    if (bad) {
      size_t i = b;
      while (good(src[i])) ++i;
      return i;
    }
  }
  return n;
}
}  // namespace

size_t copyFinite(const double* src, double* dst, size_t n) noexcept {
  // the exponent test of allFinite() (NaN and +-inf have every exponent bit set)
  return copyTested(src, dst, n, [](double v) {
    constexpr uint64_t kExponent = 0x7ff0000000000000ull;
    return (std::bit_cast<uint64_t>(v) & kExponent) != kExponent;
  });
}

size_t copyInUnit(const double* src, double* dst, size_t n) noexcept {
  return copyTested(src, dst, n, [](double v) { return (v >= 0.0) & (v <= 1.0); });
}

std::span<const double> Message::f64(std::string_view name, std::vector<uint64_t> shape) const {
  const ArrayView& a = require(name, DType::F64, shape);
  const auto* v = static_cast<const double*>(a.data);
  const size_t n = a.count();
  if (!allFinite(v, n)) {
    size_t i = 0;
    while (i < n && std::isfinite(v[i])) ++i;
    throw ProtocolError(strf("%s step %lld: array '%s' has a non-finite value at flat index %zu",
                             typeName(type), static_cast<long long>(step), a.name.c_str(), i));
  }
  return {v, n};
}

std::span<const double> Message::f64Checked(std::string_view name,
                                            std::vector<uint64_t> shape) const {
  const ArrayView& a = require(name, DType::F64, shape);
  return {static_cast<const double*>(a.data), a.count()};
}

std::span<const int64_t> Message::i64(std::string_view name, std::vector<uint64_t> shape) const {
  const ArrayView& a = require(name, DType::I64, shape);
  return {static_cast<const int64_t*>(a.data), a.count()};
}

std::span<const uint8_t> Message::u8(std::string_view name, std::vector<uint64_t> shape) const {
  const ArrayView& a = require(name, DType::U8, shape);
  return {static_cast<const uint8_t*>(a.data), a.count()};
}

std::map<std::string, std::string> Message::keyValues() const {
  std::map<std::string, std::string> kv;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    const auto eq = line.find('=');
    if (eq == std::string::npos || eq == 0) continue;
    kv[line.substr(0, eq)] = line.substr(eq + 1);
  }
  return kv;
}

std::string keyValueText(const std::vector<std::pair<std::string, std::string>>& kv) {
  std::string out;
  for (const auto& [k, v] : kv) out += k + "=" + v + "\n";
  return out;
}

bool isHeartbeat(const zmq::message_t& header) {
  if (header.size() != kHeaderBytes) return false;
  const auto* p = static_cast<const uint8_t*>(header.data());
  return std::memcmp(p, kMagic, 4) == 0 && load<uint16_t>(p + 4) == kVersion &&
         load<uint16_t>(p + 6) == static_cast<uint16_t>(Type::Heartbeat);
}

zmq::message_t headerOnly(Type t) {
  Message m(t);
  auto frames = m.encode();
  return std::move(frames[0]);
}

}  // namespace celeris::wire
