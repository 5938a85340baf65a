// mIFEM (DESIGN §3; Wang & Zhang, CMAME 267 (2013)): traction from the background stress on the
// body's wetted faces; indicator by k^3 samples per element; coupling force with the direct-forcing
// velocity correction and the nodal mass change towards the body's density.
#include "coupler/method.hpp"

#include "core/error.hpp"

namespace celeris::coupler {

namespace {

class Mifem final : public Method {
public:
  explicit Mifem(const scene::Scene& s)
      : k_(s.coupling->samples),
        cells_(s.coupling->quadrature == "cell"),
        background_stress_(s.coupling->artificial_stress == "cancel"),
        pin_(s.coupling->interface_velocity == "pin") {}
  std::string name() const override { return "mifem"; }
  // stencil of the stress interpolation (1) + nearest-real search (4) + one cell of motion
  int margin() const override { return 6; }

  void bodyForce(Background& bg, const Body& body, std::vector<double>& node_force,
                 MethodStats& stats) override {
    deposit(bg, body, stats);
    WindowView w = bg.view();
    node_force.resize(3 * body.nodes());  // traction() zeroes it
    traction(bg.geom, w, body.nodes(), body.x.data(), body.faces.size() / 4, body.faces.data(),
             body.wetted.data(), node_force.data(), &stats.power_background, stats.counts);
  }

  void backgroundForce(Background& bg, const Body& body, double dt, double v_shift,
                       MethodStats& stats) override {
    deposit(bg, body, stats);
    WindowView w = bg.view();
    if (pin_) {
      const size_t nn = static_cast<size_t>(w.nodes());
      if (bg.node_pin_weight.size() != nn) {
        bg.node_pin_weight.assign(nn, 0.0);
        bg.node_pin_velocity.assign(3 * nn, 0.0);
        bg.pin_scratch.assign(nn, 0.0);
      }
      // the body's velocity at the time level of the force (v + v_shift a): under css its
      // v^{n+1/2} for the background's t^{n+1} (half a step behind, as the scheme's traction),
      // under css-offset v^{n+1/2} from v^{n-1/2} + dt a^{n-1}, the background's new level
      interfaceVelocity(bg.geom, w, body.elems(), body.hex8.data(), body.alive.data(),
                        body.x.data(), body.v.data(), body.a.data(), v_shift,
                        bg.node_pin_weight.data(), bg.node_pin_velocity.data(),
                        bg.pin_scratch.data());
    }
    if (cells_) {
      // with pin, a node's share of the direct forcing is scaled by its weight: the nodes the
      // background pins get it, the fluid nodes of partly covered cells are not pulled towards
      // the body by a fixed fraction per step (docs/coupling.md, "Interface velocity")
      couplingForceCells(bg.geom, w, dt, v_shift, pin_ ? bg.node_pin_weight.data() : nullptr,
                         background_stress_);
      return;
    }
    const double* v = v_.data();
    if (v_shift != 0) {
      vs_.resize(v_.size());
      for (size_t i = 0; i < v_.size(); ++i) vs_[i] = v_[i] + v_shift * a_[i];
      v = vs_.data();
    }
    couplingForce(bg.geom, w, n_, x_.data(), w_.data(), v, a_.data(), rho_.data(), sig_.data(),
                  dt, stats.counts, background_stress_);
  }

private:
  /// Sample the body once per state, deposit once per state and window.
  void deposit(Background& bg, const Body& body, MethodStats& stats) {
    if (body.version != sampled_) {
      const size_t cap = body.elems() * static_cast<size_t>(k_ * k_ * k_);
      if (x_.size() != 3 * cap) {
        x_.resize(3 * cap), w_.resize(cap), v_.resize(3 * cap), a_.resize(3 * cap);
        rho_.resize(cap), sig_.resize(6 * cap), elem_.resize(cap), ext_.resize(3 * cap);
      }
      KernelCounts c;
      n_ = sampleBody(body.elems(), body.hex8.data(), body.alive.data(), body.x.data(),
                      body.v.data(), body.a.data(), body.stress.data(), body.density.data(), k_,
                      0.0, x_.data(), w_.data(), v_.data(), a_.data(), rho_.data(), sig_.data(),
                      elem_.data(), c, ext_.data());
      sample_counts_ = c;
      double vol = 0;
      for (size_t q = 0; q < n_; ++q) vol += w_[q];
      volume_  = vol;
      sampled_ = body.version;
      deposited_window_ = -1;
    }
    if (deposited_window_ != bg.window_version || deposited_sample_ != sampled_) {
      WindowView w = bg.view();
      KernelCounts c;
      if (cells_) {
        depositBody(bg.geom, w, n_, x_.data(), w_.data(), v_.data(), a_.data(), rho_.data(),
                    sig_.data(), ext_.data(), c);
      } else {
        indicator(bg.geom, w, n_, x_.data(), w_.data(), c, ext_.data());
      }
      deposit_counts_ = c;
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

  int k_;
  bool cells_, pin_;
  bool background_stress_;  ///< cancel the background's stress (artificial_stress: cancel)
  size_t n_ = 0;
  long sampled_ = -1, deposited_window_ = -1, deposited_sample_ = -1;
  double volume_ = 0, art_volume_ = 0;
  KernelCounts sample_counts_, deposit_counts_;
  std::vector<double> x_, w_, v_, a_, rho_, sig_, ext_, vs_;
  std::vector<int64_t> elem_;
};

}  // namespace

std::unique_ptr<Method> makeMifem(const scene::Scene& scene) {
  return std::make_unique<Mifem>(scene);
}

}  // namespace celeris::coupler
