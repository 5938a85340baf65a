// mIFEM (DESIGN §3; Wang & Zhang, CMAME 267 (2013)): traction from the background stress on the
// body's wetted faces; indicator by k^3 samples per element; coupling force with the direct-forcing
// velocity correction and the nodal mass change towards the body's density.
#include "coupler/method.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <memory>

#include "core/error.hpp"
#include "coupler/workers.hpp"

namespace celeris::coupler {

namespace {

class Mifem final : public Method {
public:
  explicit Mifem(const scene::Scene& s)
      : k_(s.coupling->samples),
        cells_(s.coupling->quadrature == "cell"),
        background_stress_(s.coupling->artificial_stress == "cancel"),
        pin_(s.coupling->interface_velocity == "pin"),
        workers_(s.coupling->threads) {}
  std::string name() const override { return "mifem"; }
  void prepare(bool soon) override { soon ? workers_.wake() : workers_.rest(); }
  void parallel(const std::function<void(int, int)>& f) override {
    const Workers::Hold hold(workers_);
    const int nt = workers_.size();
    workers_.run([&](int t) { f(t, nt); });
  }
  PhaseTimes phaseTimes() const override {
    PhaseTimes p = phases_;
    const Workers::Stats s = workers_.stats();
    p.runs = s.runs, p.extra_parts = s.extra_parts, p.wakes = s.wakes, p.wake_s = s.wake_s;
    return p;
  }
  // stencil of the stress interpolation (1) + nearest-real search (4) + one cell of motion
  int margin() const override { return 6; }

  void bodyForce(Background& bg, const Body& body, std::vector<double>& node_force,
                 MethodStats& stats) override {
    const Workers::Hold hold(workers_);  // the runs below in a row
    deposit(bg, body, stats);
    const Timed timed(*this, 4);
    WindowView w = bg.view();
    if (memo_data_ != bg.data_version) {
      // the substituted stresses are memoised per deposit and background data: new data since
      // the last traction on this deposit (css-offset's first step) starts the memos afresh
      std::fill(bg.real_state.begin(), bg.real_state.end(), 0);
      for (int t = 1; t < workers_.size(); ++t) {
        std::fill(memo_state_[t].begin(), memo_state_[t].end(), 0);
      }
      memo_data_ = bg.data_version;
    }
    node_force.resize(3 * body.nodes());  // tractionScatter() zeroes it
    const size_t nf = body.faces.size() / 4;
    const int nt = workers_.size();
    // the wetted faces (the only ones loaded) in nt ranges of about as many each, each thread
    // with its own memo of substituted stresses; then the nodal sums in the order of the faces
    // and the power over the wetted faces' nodes in node order, as traction() does (every other
    // node's force is 0): the same values whatever nt
    // (the lists once per surface: Body::surface_version)
    if (wet_surface_ != body.surface_version || wet_node_count_ != body.nodes()) {
      wet_faces_.clear();
      wet_nodes_.clear();
      std::vector<uint8_t> on(body.nodes(), 0);
      for (size_t f = 0; f < nf; ++f) {
        if (!body.wetted[f]) continue;
        wet_faces_.push_back(f);
        for (int b = 0; b < 4; ++b) on[body.faces[4 * f + b]] = 1;
      }
      for (size_t i = 0; i < on.size(); ++i)
        if (on[i]) wet_nodes_.push_back(static_cast<int64_t>(i));
      wet_surface_    = body.surface_version;
      wet_node_count_ = body.nodes();
    }
    size_t cut[kMaxThreads + 1];
    cut[0] = 0, cut[nt] = nf;
    for (int t = 1; t < nt; ++t) {
      const size_t q = wet_faces_.size() * static_cast<size_t>(t) / static_cast<size_t>(nt);
      cut[t] = q < wet_faces_.size() ? wet_faces_[q] : nf;
    }
    face_force_.resize(16 * nf);
    KernelCounts counts[kMaxThreads];
    workers_.run([&](int t) {
      WindowView wt = w;
      if (t > 0) wt.real_stress = memo_stress_[t].data(), wt.real_state = memo_state_[t].data();
      tractionFaces(bg.geom, wt, body.x.data(), cut[t], cut[t + 1], body.faces.data(),
                    body.wetted.data(), face_force_.data(), counts[t]);
    });
    for (int t = 0; t < nt; ++t) merge(stats.counts, counts[t]);
    tractionScatter(body.nodes(), nf, body.faces.data(), body.wetted.data(), face_force_.data(),
                    node_force.data());
    const size_t nw = wet_nodes_.size();
    if (nt == 1 || nw < 4096) {
      stats.power_background = tractionPowerAt(bg.geom, w, nw, wet_nodes_.data(), body.x.data(),
                                               node_force.data());
      return;
    }
    // a large surface: the nodes' terms in parts, summed in node order
    power_term_.resize(nw);
    power_used_.resize(nw);
    workers_.run([&](int t) {
      size_t i0, i1;
      splitRange(nw, t, nt, i0, i1);
      i0 &= ~size_t{3}, i1 = t == nt - 1 ? nw : i1 & ~size_t{3};  // (groups of 4 lanes)
      tractionPowerTermsAt(bg.geom, w, i0, i1, wet_nodes_.data(), body.x.data(),
                           node_force.data(), power_term_.data(), power_used_.data());
    });
    stats.power_background = tractionPowerTermsSum(nw, power_term_.data(), power_used_.data());
  }

  void backgroundForce(Background& bg, const Body& body, double dt, double v_shift,
                       MethodStats& stats) override {
    const Workers::Hold hold(workers_);  // the runs below in a row
    deposit(bg, body, stats);
    WindowView w = bg.view();
    if (pin_) {
      const double vs = v_shift;
      if (pin_done_ && pin_key_.version == body.version && pin_key_.window == bg.window_version &&
          pin_key_.outputs == bg.out_generation &&
          std::memcmp(&pin_key_.v_shift, &vs, sizeof vs) == 0 &&
          bg.node_pin_weight.size() == static_cast<size_t>(w.nodes())) {
        ++phases_.early_pin_used;  // made by early() for this very state, window and level
      } else {
        if (pin_done_) ++phases_.early_pin_redone;
        const Timed timed(*this, 2);
        runPin(bg, body, w, v_shift, nullptr);
      }
      pin_done_ = false;
    }
    if (cells_) {
      const bool leave_out = pin_ && bg.pin_imposed;
      if (leave_out) {
        // the deposit lanes of the cells the force reads: those with a node the background does
        // not pin (deposit() made the volumes alone; docs/coupling.md, "What pin leaves out")
        const Timed timed(*this, 1);
        const size_t nc = static_cast<size_t>(w.cells());
        need_.resize(nc);
        const int nt = workers_.size();
        long needed[kMaxThreads] = {}, covered[kMaxThreads] = {};
        workers_.run([&](int t) {
          size_t k0, k1;
          splitRange(static_cast<size_t>(w.nc[2]), t, nt, k0, k1);
          needed[t] = pinNeededCells(w, bg.pinWeightOut(), need_.data(),
                                     static_cast<long>(k0), static_cast<long>(k1), &covered[t]);
        });
        long needed_cells = 0, covered_cells = 0;
        for (int t = 0; t < nt; ++t) needed_cells += needed[t], covered_cells += covered[t];
        // the next deposit in two passes only while few cells need their lanes (a body mostly
        // within the ramp, a thin plate, needs most: one pass over the samples is cheaper)
        split_next_ = 2 * needed_cells < covered_cells;
        if (deposit_split_ && needed_cells > 0) {
          const int ns = slabs_ ? nt : 1;
          const size_t np = static_cast<size_t>(w.nc[0] + w.nc[1] + w.nc[2]);
          need_planes_.resize(np * static_cast<size_t>(ns));
          workers_.run([&](int t) {
            if (t >= ns) return;
            depositNeededSlab(w, n_, box_.data(), w_.data(), v_.data(), a_.data(),
                              rho_.data(), sig_.data(), slabs_ ? &slab_[t] : nullptr,
                              need_.data(), need_planes_.data() + np * static_cast<size_t>(t));
          });
        }
      }
      const Timed timed(*this, 3);
      // with pin, a node's share of the direct forcing is scaled by its weight: the nodes the
      // background pins get it, the fluid nodes of partly covered cells are not pulled towards
      // the body by a fixed fraction per step (docs/coupling.md, "Interface velocity")
      forceCells(bg, w, dt, v_shift, pin_ ? bg.pinWeightOut() : nullptr,
                 leave_out ? need_.data() : nullptr);
      bg.out_zeroed = false;  // written
      return;
    }
    bg.out_zeroed = false;  // (couplingForce() zeroes them itself)
    const double* v = v_.data();
    if (v_shift != 0) {
      vs_.resize(v_.size());
      for (size_t i = 0; i < v_.size(); ++i) vs_[i] = v_[i] + v_shift * a_[i];
      v = vs_.data();
    }
    couplingForce(bg.geom, w, n_, x_.data(), w_.data(), v, a_.data(), rho_.data(), sig_.data(),
                  dt, stats.counts, background_stress_);
  }

  bool earlyUseful(const Background& bg) const override {
    return pin_ && cells_ && bg.pin_imposed;  // the split deposit and pin (early())
  }
  bool early(Background& bg, const Body& body, double v_shift,
             const std::function<bool()>& body_busy) override {
    pin_done_ = false;
    // the split deposit only (its first pass, the volumes, needs no stress); pin reads its
    // fractions. Nothing once the body has finished (the usual order is then as fast).
    if (!(earlyUseful(bg) && split_next_) || !body_busy()) return false;
    const double t0 = seconds();
    {
      const Workers::Serial serial(workers_);  // the body's solver has the other core
      MethodStats st;
      deposit(bg, body, st);
    }
    WindowView w = bg.view();
    runPin(bg, body, w, v_shift, &body_busy);
    pin_key_  = PinKey{body.version, bg.window_version, bg.out_generation, v_shift};
    pin_done_ = true;
    ++phases_.early_runs;
    phases_.wall[5] += seconds() - t0;
    return true;
  }

private:
  /// The pin's nodes of the window w in parts along its longest direction; with `busy`, in
  /// kEarlyParts parts, on this thread while busy() and then on the pool (every node gets the
  /// same values whatever the parts and threads: each part with the scratch of its thread).
  void runPin(Background& bg, const Body& body, const WindowView& w, double v_shift,
              const std::function<bool()>* busy) {
    const size_t nn = static_cast<size_t>(w.nodes());
    if (bg.node_pin_weight.size() != nn) {
      bg.node_pin_weight.assign(nn, 0.0);
      bg.node_pin_velocity.assign(3 * nn, 0.0);
      bg.pin_scratch.assign(nn, 0.0);
    }
    // the body's velocity at the time level of the force (v + v_shift a): under css its
    // v^{n+1/2} for the background's t^{n+1} (half a step behind, as the scheme's traction),
    // under css-offset v^{n+1/2} from v^{n-1/2} + dt a^{n-1}, the background's new level
    // the nodes in parts along the window's longest direction, each thread with its own
    // scratch for the node planes (every node gets the same values whatever the parts)
    const int nt = workers_.size();
    const int parts = busy ? kEarlyParts : nt;
    int axis = 0;
    for (int d = 1; d < 3; ++d) axis = w.nn[d] > w.nn[axis] ? d : axis;
    const size_t np = static_cast<size_t>(w.nn[0] + w.nn[1] + w.nn[2]);
    planes_.resize(np * static_cast<size_t>(nt));
    pinHints(bg, body);
    const size_t ne = body.elems();
    const size_t mapw = (pinMapsBytes(ne) + sizeof(double) - 1) / sizeof(double);
    pin_formed_.resize(ne * static_cast<size_t>(nt));
    const size_t ns = static_cast<size_t>((w.nn[0] + 1) * (w.nn[1] + 1) * (w.nn[2] + 1));
    pin_pending_.resize(ns * static_cast<size_t>(nt));
    if (pin_maps_size_ < mapw * static_cast<size_t>(nt)) {  // scratch: not zeroed
      pin_maps_size_ = mapw * static_cast<size_t>(nt);
      pin_maps_.reset(new double[pin_maps_size_]);
    }
    // the body's bounds: nodes beyond them by half a cell are out of every element's reach
    body.bounds(bounds_, bounds_ + 3);
    auto part = [&](int p, int t) {
      size_t i0, i1;
      splitRange(static_cast<size_t>(w.nn[axis]), p, parts, i0, i1);
      PinCache cache{pin_hint_.data(), pin_formed_.data() + ne * t, pin_maps_.get() + mapw * t,
                     pin_pending_.data() + ns * t};
      interfaceVelocityNodes(bg.geom, w, axis, static_cast<long>(i0), static_cast<long>(i1), ne,
                             body.hex8.data(), body.alive.data(), body.x.data(), body.v.data(),
                             body.a.data(), v_shift, bg.pinWeightOut(),
                             bg.pinVelocityOut(), bg.pin_scratch.data(),
                             planes_.data() + np * static_cast<size_t>(t), &cache, bounds_);
    };
    int first = 0;
    if (busy) {
      while (first < parts && (*busy)()) part(first++, 0);
    }
    if (first == parts) return;
    workers_.run([&](int t) {
      for (int p = first + t; p < parts; p += nt) part(p, t);
    });
  }

  static constexpr int kEarlyParts = 8;  ///< early(): the pin's parts (polls between them)
  struct PinKey {
    long version = -1, window = -1, outputs = -1;  ///< outputs: Background::out_generation
    double v_shift = 0;
  };
  PinKey pin_key_;          ///< early(): the state, window and level its pin was made for
  bool pin_done_ = false;   ///< early() made the pin the next backgroundForce() may use
  long sampled_material_ = -1;  ///< the Body::material_version of the samples' stress, density

  static double seconds() {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch())
        .count();
  }
  /// A phase's wall time, and its time in the pool's runs, from construction to destruction.
  struct Timed {
    Mifem& m;
    int phase;
    double t0;
    Workers::Stats s0;
    Timed(Mifem& mi, int p) : m(mi), phase(p), t0(seconds()), s0(mi.workers_.stats()) {}
    ~Timed() {
      const Workers::Stats s = m.workers_.stats();
      m.phases_.wall[phase] += seconds() - t0;
      m.phases_.parallel[phase] += s.run_s - s0.run_s;
      m.phases_.wait[phase] += s.wait_s - s0.wait_s;
    }
  };

  /// The pin's hints (PinCache: per window node the element it lay inside at the last step)
  /// for this step's window and mesh: kept for the nodes of the window's old box still in it
  /// when the window moves, dropped when the body's mesh is rebuilt (a new surface after
  /// erosion, another element count). The kernel checks every hint it uses (index, alive, the
  /// node inside), so this only keeps them useful.
  void pinHints(const Background& bg, const Body& body) {
    const Box3 nodes = bg.window.nodes();
    const size_t nn = static_cast<size_t>(nodes.count());
    if (body.elems() != hint_elems_ || body.faces_version != hint_faces_ ||
        pin_hint_.size() != static_cast<size_t>(hint_box_.count())) {
      pin_hint_.assign(nn, -1);
      hint_box_   = nodes;
      hint_elems_ = body.elems();
      hint_faces_ = body.faces_version;
      return;
    }
    if (nodes == hint_box_) return;
    // the window moved: each node's hint to its index in the new box
    long olo[3], onn[3], lo[3], nnd[3];
    for (int d = 0; d < 3; ++d) {
      olo[d] = hint_box_.lo[d], onn[d] = hint_box_.hi[d] - hint_box_.lo[d];
      lo[d] = nodes.lo[d], nnd[d] = nodes.hi[d] - nodes.lo[d];
    }
    std::vector<int32_t>& next = hint_next_;
    next.resize(nn);
    shiftPinHints(olo, onn, pin_hint_.data(), lo, nnd, next.data());
    pin_hint_.swap(next);
    hint_box_ = nodes;
  }

  /// Sample the body once per state, deposit once per state and window.
  void deposit(Background& bg, const Body& body, MethodStats& stats) {
    if (body.version == sampled_ && body.material_version != sampled_material_) {
      // the samples' stress and density, which came after their kinematics (early()): the
      // element's, as sampleBody() copies them
      const Timed timed(*this, 0);
      const double* es = body.stress.data();
      const double* ed = body.density.data();
      for (size_t q = 0; q < n_; ++q) {
        const size_t e = static_cast<size_t>(elem_[q]);
        rho_[q] = ed[e];
        for (int m = 0; m < 6; ++m) sig_[6 * q + m] = es[6 * e + m];
      }
      sampled_material_ = body.material_version;
      if (!deposit_split_) deposited_sample_ = -1;  // the one-pass deposit carries them
    }
    if (body.version != sampled_) {
      const Timed timed(*this, 0);
      const size_t cap = body.elems() * static_cast<size_t>(k_ * k_ * k_);
      if (x_.size() != 3 * cap) {
        x_.resize(3 * cap), w_.resize(cap), v_.resize(3 * cap), a_.resize(3 * cap);
        rho_.resize(cap), sig_.resize(6 * cap), elem_.resize(cap), ext_.resize(3 * cap);
        box_.resize(cap);
      }
      KernelCounts c;
      n_ = sample(bg.geom, body, c);
      sample_counts_ = c;
      double vol = 0;
      for (size_t q = 0; q < n_; ++q) vol += w_[q];
      volume_  = vol;
      sampled_ = body.version;
      sampled_material_ = body.material_version;
      deposited_window_ = -1;
    }
    if (deposited_window_ != bg.window_version || deposited_sample_ != sampled_) {
      const Timed timed(*this, 1);
      WindowView w = bg.view();
      KernelCounts c;
      if (cells_) {
        depositCells(bg, w, c);
      } else {
        indicator(bg.geom, w, n_, x_.data(), w_.data(), c, ext_.data());
      }
      deposit_counts_ = c;
      // the other threads' memos of substituted stresses (tractionFaces()) start afresh with
      // the window's (zeroed by the deposit)
      for (int t = 1; t < workers_.size(); ++t) {
        memo_stress_[t].resize(6 * static_cast<size_t>(w.cells()));
        memo_state_[t].assign(static_cast<size_t>(w.cells()), 0);
      }
      double v = 0;
      for (double a : bg.art_volume) v += a;
      art_volume_       = v;
      deposited_window_ = bg.window_version;
      deposited_sample_ = sampled_;
    }
    stats.body_volume       = volume_;
    stats.artificial_volume = art_volume_;
    stats.counts.bad_volume += sample_counts_.bad_volume;
    if (stats.counts.first_bad < 0) stats.counts.first_bad = sample_counts_.first_bad;
    stats.counts.outside_grid += deposit_counts_.outside_grid;
    stats.counts.outside_window += deposit_counts_.outside_window;
  }

  /// Sample the body, the elements in nt equal parts (sampleBodyRange()), and place the
  /// samples' boxes on the grid (sampleBoxes(), for the cell deposit: once, not per slab).
  size_t sample(const GridGeom& geom, const Body& body, KernelCounts& c) {
    const int nt = workers_.size();
    const size_t ne = body.elems();
    if (nt == 1) {
      const size_t n = sampleBody(ne, body.hex8.data(), body.alive.data(), body.x.data(),
                                  body.v.data(), body.a.data(), body.stress.data(),
                                  body.density.data(), k_, 0.0, x_.data(), w_.data(), v_.data(),
                                  a_.data(), rho_.data(), sig_.data(), elem_.data(), c,
                                  ext_.data());
      reach_ = SampleReach{};
      if (cells_) sampleBoxes(geom, 0, n, x_.data(), ext_.data(), box_.data(), &reach_);
      return n;
    }
    const size_t k3 = static_cast<size_t>(k_ * k_ * k_);
    size_t e_lo[kMaxThreads + 1], q_lo[kMaxThreads];
    size_t alive = 0;
    for (int t = 0; t < nt; ++t) {
      size_t e1;
      splitRange(ne, t, nt, e_lo[t], e1);
      e_lo[t + 1] = e1;
      q_lo[t]     = k3 * alive;
      for (size_t e = e_lo[t]; e < e1; ++e) alive += body.alive[e] ? 1 : 0;
    }
    KernelCounts counts[kMaxThreads];
    size_t written[kMaxThreads] = {};
    SampleReach reach[kMaxThreads];
    workers_.run([&](int t) {
      written[t] = sampleBodyRange(e_lo[t], e_lo[t + 1], q_lo[t], body.hex8.data(),
                                   body.alive.data(), body.x.data(), body.v.data(),
                                   body.a.data(), body.stress.data(), body.density.data(), k_,
                                   0.0, x_.data(), w_.data(), v_.data(), a_.data(), rho_.data(),
                                   sig_.data(), elem_.data(), counts[t], ext_.data());
      if (cells_) {
        sampleBoxes(geom, q_lo[t], q_lo[t] + written[t], x_.data(), ext_.data(), box_.data(),
                    &reach[t]);
      }
    });
    size_t n = 0;
    reach_ = SampleReach{};
    for (int t = 0; t < nt; ++t) n += written[t], merge(c, counts[t]), reach_.merge(reach[t]);
    return n;
  }

  /// depositBody() on nt slabs of the window along its longest direction, cut so that each
  /// holds about as many sample centres (every slab visits every sample: the same sums; only
  /// those whose box reaches the slab past their box's first test).
  /// Under pin, while few cells need their lanes, only the volumes (depositVolumeSlab()):
  /// backgroundForce() deposits the rest into the cells that need them once the weights are
  /// known, on the same slabs (slab_, slabs_). Either way the same bits in the cells read.
  void depositCells(Background& bg, WindowView& w, KernelCounts& c) {
    const int nt = workers_.size();
    int axis = 0;
    for (int d = 1; d < 3; ++d) axis = w.nc[d] > w.nc[axis] ? d : axis;
    deposit_split_ = pin_ && bg.pin_imposed && split_next_;
    auto part = [&](const DepositSlab* slab, KernelCounts& counts) {
      if (deposit_split_) {
        depositVolumeSlab(bg.geom, w, n_, box_.data(), w_.data(), slab, counts, &reach_);
      } else {
        depositBoxesSlab(bg.geom, w, n_, box_.data(), w_.data(), v_.data(), a_.data(),
                         rho_.data(), sig_.data(), slab, counts, &reach_);
      }
    };
    slabs_ = false;
    if (nt == 1 || w.nc[axis] < 2 * nt) {
      part(nullptr, c);
    } else {
      // sample centres per cell along the axis, then cuts at equal shares
      hist_.assign(w.nc[axis], 0);
      for (size_t q = 0; q < n_; ++q) {
        ++hist_[std::clamp<long>(box_[q].centre[axis] - w.lo[axis], 0, w.nc[axis] - 1)];
      }
      DepositSlab* slab = slab_;
      slabs_ = true;
      long cut = 0, acc = 0;
      for (int t = 0; t < nt; ++t) {
        slab[t].axis = axis;
        slab[t].lo   = w.lo[axis] + cut;
        if (t == nt - 1) {
          cut = w.nc[axis];
        } else {
          const long want = static_cast<long>(n_ * static_cast<size_t>(t + 1) / nt);
          while (cut < w.nc[axis] - (nt - 1 - t) && acc + hist_[cut] <= want) acc += hist_[cut++];
          cut = std::max(cut, slab[t].lo - w.lo[axis] + 1);
        }
        slab[t].hi = w.lo[axis] + cut;
      }
      KernelCounts counts[kMaxThreads];
      workers_.run([&](int t) { part(&slab[t], counts[t]); });
      // the first offending sample is the least of the slabs' (each counts its own)
      for (int t = 0; t < nt; ++t) {
        const long first = c.first_bad;
        merge(c, counts[t]);
        if (first >= 0 && counts[t].first_bad >= 0) c.first_bad = std::min(first, counts[t].first_bad);
      }
    }
  }

  /// couplingForceCells() on nt ranges of the window's z layers holding about as many covered
  /// cells each; the contributions across each cut are added afterwards in the serial order.
  void forceCells(Background& bg, WindowView& w, double dt, double v_shift,
                  const double* inertia_weight, const uint8_t* need) {
    const int nt = std::min<int>(workers_.size(), static_cast<int>(w.nc[2]));
    if (nt <= 1) {
      couplingForceCells(bg.geom, w, dt, v_shift, inertia_weight, background_stress_, need);
      return;
    }
    const long layer = w.nc[0] * w.nc[1];
    hist_.assign(w.nc[2], 0);
    long covered = 0;
    for (long k = 0; k < w.nc[2]; ++k) {
      if (need) {  // the cells the force runs: under pin, those pinNeededCells() kept
        for (long c = k * layer; c < (k + 1) * layer; ++c) hist_[k] += need[c];
      } else {
        for (long c = k * layer; c < (k + 1) * layer; ++c) hist_[k] += bg.art_volume[c] != 0;
      }
      covered += hist_[k];
    }
    long k_lo[kMaxThreads + 1];
    k_lo[0] = 0;
    long acc = 0, k = 0;
    for (int t = 0; t + 1 < nt; ++t) {
      const long want = covered * (t + 1) / nt;
      while (k < w.nc[2] - (nt - 1 - t) && (k <= k_lo[t] || acc + hist_[k] <= want)) acc += hist_[k++];
      k_lo[t + 1] = k;
    }
    k_lo[nt] = w.nc[2];
    bottom_.resize(static_cast<size_t>(nt) * 16 * layer);
    workers_.run([&](int t) {
      couplingForceCellsLayers(bg.geom, w, dt, v_shift, k_lo[t], k_lo[t + 1],
                               bottom_.data() + 16 * layer * t, inertia_weight,
                               background_stress_, need);
    });
    for (int t = 1; t < nt; ++t) {
      couplingForceCellsBottom(w, k_lo[t], bottom_.data() + 16 * layer * t, inertia_weight,
                               need);
    }
  }

  /// Add a part's counts to the whole's, as one serial pass would have counted them.
  static void merge(KernelCounts& into, const KernelCounts& part) {
    into.outside_grid += part.outside_grid;
    into.outside_window += part.outside_window;
    into.bad_volume += part.bad_volume;
    into.no_real_cell += part.no_real_cell;
    if (into.first_bad < 0) into.first_bad = part.first_bad;
  }

  static constexpr int kMaxThreads = 64;
  int k_;
  bool cells_;
  bool background_stress_;  ///< cancel the background's stress (artificial_stress: cancel)
  bool pin_;                ///< interface_velocity: pin
  Workers workers_;
  PhaseTimes phases_;
  SampleReach reach_;  ///< of the samples' boxes (sample(), for depositBoxesSlab())
  std::vector<double> face_force_, bottom_, planes_, power_term_;
  std::vector<uint8_t> power_used_;
  std::vector<size_t> wet_faces_;  ///< bodyForce(): the wetted faces
  std::vector<int64_t> wet_nodes_;  ///< and their nodes, ascending
  long wet_surface_      = -1;  ///< the Body::surface_version of the two lists
  size_t wet_node_count_ = 0;
  std::vector<double> memo_stress_[kMaxThreads];
  std::vector<uint8_t> memo_state_[kMaxThreads];
  std::vector<long> hist_;
  DepositSlab slab_[kMaxThreads];  ///< depositCells()'s slabs (when slabs_), for the needed cells
  bool slabs_ = false;
  std::vector<uint8_t> need_;  ///< under pin: the cells whose deposit the force reads
  std::vector<uint8_t> need_planes_;  ///< depositNeededSlab()'s scratch, per slab
  double bounds_[6] = {};  ///< the body's node bounds (lo, hi), for pin's reach
  bool deposit_split_ = false;  ///< the last deposit made the volumes alone (pin: the lanes follow)
  bool split_next_    = true;   ///< whether the next deposit is split (few cells needed last time)
  long memo_data_ = -1;  ///< bg.data_version the memos of substituted stresses were made with
  size_t n_ = 0;
  long sampled_ = -1, deposited_window_ = -1, deposited_sample_ = -1;
  double volume_ = 0, art_volume_ = 0;
  KernelCounts sample_counts_, deposit_counts_;
  std::vector<double> x_, w_, v_, a_, rho_, sig_, ext_, vs_;
  std::vector<SampleBox> box_;  ///< the samples' boxes on the grid (quadrature: cell)
  std::vector<int64_t> elem_;
  // pin's hints between steps (pinHints()): per node of the window box hint_box_, for the mesh
  // with hint_elems_ elements and surface version hint_faces_
  std::vector<int32_t> pin_hint_, hint_next_, pin_pending_;
  std::vector<uint8_t> pin_formed_;  ///< per thread, the kernel's scratch (PinCache)
  std::unique_ptr<double[]> pin_maps_;
  size_t pin_maps_size_ = 0;
  Box3 hint_box_;
  size_t hint_elems_ = 0;
  long hint_faces_   = -1;
};

}  // namespace

std::unique_ptr<Method> makeMifem(const scene::Scene& scene) {
  return std::make_unique<Mifem>(scene);
}

}  // namespace celeris::coupler
