// Compiled stance flow of nvc_pin's hybrid (legged) discretization: one C++ loop over a horizon
// instead of one Python call per step, events included.
//
// It mirrors nvc_pin/dynamics/hybrid/ (contact.py, flow.py, events.py, guard.py, impact.py, relabel.py and
// the fast paths of discretization.py) operation for operation, so the states, event times and
// Jacobians equal the pure-Python path to rounding (tested):
//   * stance: pinocchio::constraintDynamics with one CONTACT_3D at the stance toe, the proximal
//     settings of contact.py; derivatives from computeConstraintDynamicsDerivatives;
//   * semi-implicit Euler v' = v + h a, q' = q (+) h v'; RK4 (values only, the plant);
//   * guard phi = z_swing - z_ground crossing from above, armed when the swing foot leads the stance
//     foot by more than min_lead [m] (or, after set_backward(true), trails it by more than min_lead
//     while moving backward: a backward step); the crossing located by the safeguarded secant of events.py;
//   * reset: plastic impulseDynamics at the swing toe, then the leg relabelling permutation;
//   * the Jacobian of a step holding an impact includes how the event time moves with the state.
// The flat fast path only (nq == nv, q (+) dq = q + dq), as discretization.py's _fast().
// After set_pinned(chain, leg), the stance acceleration and its derivatives come from the biped's chain
// pinned at the stance toe instead (PinnedStance of nvc_pin/systems/biped/pinned.py, the same map
// operation for operation), and the guard reads the feet in closed form (use_planar_feet, checked against
// forward kinematics when it is set); the impact and the plant's contact force stay on the floating model.
// nvc_update runs NVC's whole update (algorithm_one.hpp) on these rollouts and sweeps, in one call.
// Arrays are C-contiguous numpy arrays: X (N+1, nq+nv), tau (N, nv), Fx (N*2nv, 2nv), Fu (N*2nv, nu).
#include "common.hpp"
#include "algorithm_one.hpp"
#include "trajectory_cost.hpp"
#include "pin_calls.hpp"

#include <cmath>
#include <memory>
#include <vector>

using CModel = pinocchio::RigidConstraintModel;
using CData = pinocchio::RigidConstraintData;
using Settings = pinocchio::ProximalSettings;

// The biped's stance on its chain pinned at the stance toe (PinnedStance in nvc_pin/systems/biped/pinned.py):
// floating q = (x_hip, z_hip, q1, q2, q3), chain q_p = (q1, q2 - q1, q3 - q1), tau_p = S(q1)^T tau,
// a = E(q1) a_p + (the hip's centripetal term), with the hip `leg` [m] up the stance leg from the toe.
class PinnedStance {
 public:
  // step_fn, jac_fn: the chain's generated Euler step and its Jacobian (nvc_pin/backends/generated.py),
  // by address, or 0 for Pinocchio's aba and computeABADerivatives. Called with dt = 1, the step's
  // v' - v is the chain's acceleration and the v' rows of its Jacobian are [da/dq, I + da/dv], da/dtau.
  PinnedStance(const Model& chain, double leg, std::size_t step_fn, std::size_t jac_fn)
      : m_(chain), d_(chain), L_(leg), step_(reinterpret_cast<Fn>(step_fn)), jac_(reinterpret_cast<Fn>(jac_fn)) {
    check(m_.nq == 3 && m_.nv == 3, "set_pinned: the pinned chain must have 3 coordinates");
    check(leg > 0.0, "set_pinned: leg must be positive");
    check(step_ || !jac_, "set_pinned: a generated Jacobian needs the generated step");
  }
  // the floating acceleration a (5) at x (10) under tau (5)
  void accel(const Vec& x, const Vec& tau, Vec& a) {
    args(x, tau);
    if (step_) {
      step_(in_.data(), y_.data());
      ap_ = y_.tail<3>() - vp_;
    } else {
      pin_calls::aba(m_, d_, qp_, vp_, tp_);
      ap_ = d_.ddq;
    }
    floating(x, ap_, a);
  }
  // a and its derivatives (5 x 5) with respect to q, v and tau
  void derivs(const Vec& x, const Vec& tau, Vec& a, Mat& dq, Mat& dv, Mat& dt) {
    args(x, tau);
    if (jac_) {
      step_(in_.data(), y_.data());
      ap_ = y_.tail<3>() - vp_;
      in_.tail<3>() = y_.head<3>();
      jac_(in_.data(), yj_.data());
      Eigen::Map<const Eigen::Matrix<double, 6, 6, Eigen::RowMajor>> Fx(yj_.data());
      Eigen::Map<const Eigen::Matrix<double, 6, 3, Eigen::RowMajor>> Ft(yj_.data() + 36);
      Aq_ = Fx.block<3, 3>(3, 0);
      Av_ = Fx.block<3, 3>(3, 3) - Eigen::Matrix3d::Identity();
      Mi_ = Ft.block<3, 3>(3, 0);
    } else {
      pin_calls::aba_derivatives(m_, d_, qp_, vp_, tp_);
      ap_ = d_.ddq;
      Aq_ = d_.ddq_dq;
      Av_ = d_.ddq_dv;
      Mi_ = d_.Minv;
    }
    const Eigen::Vector3d ap = ap_;
    const Eigen::Matrix3d &Aq = Aq_, &Av = Av_, &Mi = Mi_;
    const double phi = x[2], w = x[7], c = std::cos(phi), s = std::sin(phi);
    Eigen::Matrix<double, 3, 5> Dq = Eigen::Matrix<double, 3, 5>::Zero(), Dv = Dq, Dt = Dq;
    Dq.col(2) = Aq.col(0) - Aq.col(1) - Aq.col(2) + Mi.col(0) * (-L_ * s * tau[0] - L_ * c * tau[1]);
    Dq.col(3) = Aq.col(1);
    Dq.col(4) = Aq.col(2);
    Dv.col(2) = Av.col(0) - Av.col(1) - Av.col(2);
    Dv.col(3) = Av.col(1);
    Dv.col(4) = Av.col(2);
    Dt.col(0) = L_ * c * Mi.col(0);
    Dt.col(1) = -L_ * s * Mi.col(0);
    Dt.col(2) = Mi.col(0);
    Dt.col(3) = Mi.col(0) + Mi.col(1);
    Dt.col(4) = Mi.col(0) + Mi.col(2);
    lift(c, s, Dq, dq);
    lift(c, s, Dv, dv);
    lift(c, s, Dt, dt);
    const double al = ap[0];
    dq(0, 2) += L_ * (-s * al - c * w * w);
    dq(1, 2) += L_ * (-c * al + s * w * w);
    dv(0, 2) += -2.0 * L_ * s * w;
    dv(1, 2) += -2.0 * L_ * c * w;
    floating(x, ap, a);
  }

 private:
  void args(const Vec& x, const Vec& tau) {
    const double phi = x[2], c = std::cos(phi), s = std::sin(phi);
    qp_ << phi, x[3] - phi, x[4] - phi;
    vp_ << x[7], x[8] - x[7], x[9] - x[7];
    tp_ << L_ * c * tau[0] - L_ * s * tau[1] + tau[2] + tau[3] + tau[4], tau[3], tau[4];
    in_ << qp_, vp_, tp_, 1.0, qp_;  // the generated functions' input [q, v, tau, dt (, q')]
  }
  // rows of E D for a 3 x 5 D: the hip (L cos, -L sin) times row 0; the angles (r0, r0 + r1, r0 + r2)
  void lift(double c, double s, const Eigen::Matrix<double, 3, 5>& D, Mat& out) {
    out.resize(5, 5);
    out.row(0) = L_ * c * D.row(0);
    out.row(1) = -L_ * s * D.row(0);
    out.row(2) = D.row(0);
    out.row(3) = D.row(0) + D.row(1);
    out.row(4) = D.row(0) + D.row(2);
  }
  template <class A>
  void floating(const Vec& x, const A& ap, Vec& a) {
    const double phi = x[2], w = x[7], c = std::cos(phi), s = std::sin(phi), al = ap[0];
    a.resize(5);
    a << L_ * (c * al - s * w * w), L_ * (-s * al - c * w * w), al, al + ap[1], al + ap[2];
  }
  using Fn = void (*)(const double*, double*);
  Model m_;
  Data d_;
  double L_;
  Fn step_, jac_;
  Eigen::Vector3d qp_, vp_, tp_, ap_;
  Eigen::Matrix3d Aq_, Av_, Mi_;
  Eigen::Matrix<double, 13, 1> in_;
  Eigen::Matrix<double, 6, 1> y_;
  Eigen::Matrix<double, 54, 1> yj_;
};

class HybridSweeps {
 public:
  HybridSweeps(const Model& model, const CModel& stance, const CModel& impact, const Settings& stance_settings,
               const Settings& impact_settings, const Eigen::Ref<const RowMat>& B, double dt, int swing_id,
               int stance_id, double ground, double min_lead, const Eigen::Ref<const Vec>& perm_x,
               const Eigen::Ref<const Vec>& perm_dx)
      : m_(model), d_(model), dg_(model), di_(model), st_(stance_settings), ist_(impact_settings), B_(B), dt_(dt),
        sw_(swing_id), stn_(stance_id), z0_(ground), lead_(min_lead) {
    nq_ = m_.nq;
    nv_ = m_.nv;
    n_ = 2 * nv_;
    check(nq_ == nv_, "HybridSweeps: the compiled path needs a flat model (nq == nv)");
    check(B_.rows() == nv_, "HybridSweeps: B must have nv rows");
    check(perm_x.size() == nq_ + nv_ && perm_dx.size() == n_, "HybridSweeps: permutation sizes");
    check(sw_ >= 0 && sw_ < (int)m_.nframes && stn_ >= 0 && stn_ < (int)m_.nframes, "HybridSweeps: frame ids");
    nu_ = B_.cols();
    cms_.push_back(stance);
    cds_.push_back(CData(stance));
    pin_calls::init_constraint_dynamics(m_, d_, cms_, cds_);
    icms_.push_back(impact);
    icds_.push_back(CData(impact));
    pin_calls::init_constraint_dynamics(m_, di_, icms_, icds_);
    for (Eigen::Index i = 0; i < perm_x.size(); ++i) px_.push_back((int)perm_x[i]);
    for (Eigen::Index i = 0; i < perm_dx.size(); ++i) pdx_.push_back((int)perm_dx[i]);
    I_ = Mat::Identity(nv_, nv_);
    Jf_ = pinocchio::Data::Matrix6x::Zero(6, nv_);
  }

  // x's configuration and velocity as the Eigen::VectorXd that Pinocchio's library takes (pin_calls.hpp),
  // in buffers of this object: no allocation per call once they have their size
  const Vec& conf(const Vec& x) {
    q_buf_ = x.head(nq_);
    return q_buf_;
  }
  const Vec& vel(const Vec& x) {
    v_buf_ = x.tail(nv_);
    return v_buf_;
  }

  // --------------------------------------------------------- pieces (as in nvc_pin/dynamics/hybrid/*.py)
  // constrained acceleration at x (in d_.ddq); the stance kinematics of x stay in d_
  const Vec& accel(const Vec& x, const Vec& tau) {
    if (pin_) {
      px_last_ = x;
      pt_last_ = tau;
      pin_->accel(x, tau, pa_);
      return pa_;
    }
    pin_calls::constraint_dynamics(m_, d_, conf(x), vel(x), tau, cms_, cds_, st_);
    return d_.ddq;
  }
  // the stance contact force (3,) [N, world-aligned] of the last accel() call
  Eigen::Vector3d contact_force() {
    if (!pin_) return cds_[0].contact_force.linear();
    // the slides' row of rnea(q, v, a) - tau (PinnedStance.contact_force)
    pin_calls::rnea(m_, d_, px_last_.head(nq_), px_last_.tail(nv_), pa_);
    return Eigen::Vector3d(d_.tau[0] - pt_last_[0], 0.0, d_.tau[1] - pt_last_[1]);
  }
  double stance_guard(const Vec& x) {  // phi at x, the state of the last accel() call
    if (pin_) return guard(x);
    pin_calls::update_frame_placement(m_, d_, sw_);
    return d_.oMf[sw_].translation()[2] - z0_;
  }
  // PinnedStance: the stance from the chain pinned at the stance toe (discretization.py passes it)
  void set_pinned(const Model& chain, double leg, std::size_t step_fn, std::size_t jac_fn) {
    check(nq_ == 5 && nv_ == 5, "set_pinned: the biped's floating model has 5 coordinates");
    pin_.reset(new PinnedStance(chain, leg, step_fn, jac_fn));
    use_planar_feet();
  }
  double guard(const Vec& x) {  // FootGuard.value
    if (planar_) return toe(sw_toe_, x)[1] - z0_;
    fk_guard(x);
    return dg_.oMf[sw_].translation()[2] - z0_;
  }
  bool armed(const Vec& x) {  // FootGuard.armed
    double lead;
    if (planar_) {
      lead = toe(sw_toe_, x)[0] - toe(st_toe_, x)[0];
    } else {
      fk_guard(x);
      lead = dg_.oMf[sw_].translation()[0] - dg_.oMf[stn_].translation()[0];
    }
    if (lead > lead_) return true;
    if (!back_ || !(lead < -lead_)) return false;
    return swing_vx(x) < 0.0;
  }
  void fk_guard(const Vec& x) {  // the feet's placements by forward kinematics
    pin_calls::forward_kinematics(m_, dg_, x.head(nq_));
    pin_calls::update_frame_placement(m_, dg_, sw_);
    pin_calls::update_frame_placement(m_, dg_, stn_);
  }
  double swing_vx(const Vec& x) {  // the swing foot's horizontal velocity [m/s]
    if (planar_) {
      const PlanarToe& t = sw_toe_;
      const double c = std::cos(x[t.iq]), s = std::sin(x[t.iq]);
      return x[nq_] + (-t.fx * s + t.fz * c) * x[nq_ + t.iq];
    }
    pin_calls::forward_kinematics(m_, dg_, x.head(nq_), x.tail(nv_));
    return pin_calls::frame_velocity(m_, dg_, sw_, pinocchio::LOCAL_WORLD_ALIGNED).linear()[0];
  }
  // A foot of the planar biped in closed form: (x, z) = hip + (tx, tz) + R_y(q[iq]) (fx, fz), the hip
  // (q[0], q[1]) on the two slides (see use_planar_feet).
  struct PlanarToe {
    int iq = 0;
    double tx = 0, tz = 0, fx = 0, fz = 0;
  };
  Eigen::Vector2d toe(const PlanarToe& t, const Vec& x) const {
    const double c = std::cos(x[t.iq]), s = std::sin(x[t.iq]);
    return Eigen::Vector2d(x[0] + t.tx + t.fx * c + t.fz * s, x[1] + t.tz - t.fx * s + t.fz * c);
  }
  PlanarToe planar_toe(pinocchio::FrameIndex f) const {
    const auto& fr = m_.frames[f];
    const auto& J = m_.jointPlacements[fr.parentJoint];
    PlanarToe t;
    t.iq = m_.joints[fr.parentJoint].idx_q();
    t.tx = J.translation()[0];
    t.tz = J.translation()[2];
    t.fx = fr.placement.translation()[0];
    t.fz = fr.placement.translation()[2];
    return t;
  }
  // The feet in closed form when the model is the planar biped (each foot's joint a revolute about y
  // on the hip's slides): checked against forward kinematics at fixed states, kept only if they agree
  // to 1e-12 [m, m/s] (else the guard keeps forward kinematics). Returns whether it is used.
  bool use_planar_feet() {
    sw_toe_ = planar_toe(sw_);
    st_toe_ = planar_toe(stn_);
    planar_ = false;
    Vec x(nq_ + nv_);
    double worst = 0.0;
    for (int i = 0; i < 8; ++i) {
      for (int j = 0; j < nq_ + nv_; ++j) x[j] = std::sin(1.7 * i + 0.9 * j + 0.3) * (j < nq_ ? 0.8 : 2.0);
      fk_guard(x);
      const Eigen::Vector3d sw = dg_.oMf[sw_].translation(), st = dg_.oMf[stn_].translation();
      const double vx = swing_vx(x);
      planar_ = true;
      const Eigen::Vector2d a = toe(sw_toe_, x), b = toe(st_toe_, x);
      worst = std::max({worst, std::abs(a[0] - sw[0]), std::abs(a[1] - sw[2]), std::abs(b[0] - st[0]),
                        std::abs(b[1] - st[2]), std::abs(swing_vx(x) - vx)});
      planar_ = false;
    }
    planar_ = worst <= 1e-12;
    return planar_;
  }
  void set_backward(bool on) { back_ = on; }  // FootGuard.backward
  bool planar_feet() const { return planar_; }  // whether the guard runs on the closed-form feet
  void from_acc(const Vec& x, const Vec& a, double h, Vec& out) {  // EulerFlow.from_acceleration
    out.resize(nq_ + nv_);
    Vec vn = x.tail(nv_) + h * a;
    Vec dq = h * vn;
    Vec qn(nq_);
    pin_calls::integrate(m_, conf(x), dq, qn);
    out.head(nq_) = qn;
    out.tail(nv_) = vn;
  }
  void f_rk(const Vec& x, const Vec& tau, Vec& out) {  // RK4Flow._f
    out.resize(n_);
    out.head(nv_) = x.tail(nv_);
    out.tail(nv_) = accel(x, tau);
  }
  void oplus(const Vec& x, const Vec& dx, Vec& out) {  // RK4Flow._oplus
    out.resize(nq_ + nv_);
    Vec qn(nq_);
    dq_buf_ = dx.head(nv_);
    pin_calls::integrate(m_, conf(x), dq_buf_, qn);
    out.head(nq_) = qn;
    out.tail(nv_) = x.tail(nv_) + dx.tail(nv_);
  }
  void rk4(const Vec& x, const Vec& tau, double h, Vec& out) {  // RK4Flow.step
    Vec k1, k2, k3, k4, xs;
    f_rk(x, tau, k1);
    oplus(x, (0.5 * h) * k1, xs);
    f_rk(xs, tau, k2);
    oplus(x, (0.5 * h) * k2, xs);
    f_rk(xs, tau, k3);
    oplus(x, h * k3, xs);
    f_rk(xs, tau, k4);
    oplus(x, (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4), out);
  }
  void flow(bool rk, const Vec& x, const Vec& tau, double h, Vec& out) {  // flow.step
    if (rk) {
      rk4(x, tau, h, out);
    } else {
      Vec a = accel(x, tau);
      from_acc(x, a, h, out);
    }
  }
  // events.locate_crossing with g(s) = phi(step(x, s)); a != nullptr: Euler from the known acceleration
  double locate(bool rk, const Vec& x, const Vec* a, const Vec& tau, double h, double g0, double gh) {
    if (gh == 0.0) return h;
    const double tol = 1e-12, phi_tol = 1e-13;
    double lo = 0.0, hi = h, glo = g0, ghi = gh, s = hi;
    int side = 0;
    Vec xs;
    for (int it = 0; it < 60; ++it) {
      s = (lo * ghi - hi * glo) / (ghi - glo);
      if (!(lo < s && s < hi)) s = 0.5 * (lo + hi);
      if (a) from_acc(x, *a, s, xs); else flow(rk, x, tau, s, xs);
      double gs = guard(xs);
      if (std::abs(gs) <= phi_tol || hi - lo <= tol) return s;
      if (gs > 0.0) {
        lo = s; glo = gs;
        if (side == 1) ghi *= 0.5;
        side = 1;
      } else {
        hi = s; ghi = gs;
        if (side == -1) glo *= 0.5;
        side = -1;
      }
    }
    return s;
  }
  // HybridDiscretization._crossing: true and (s, xm) for an armed crossing of a step from x to x1
  bool crossing(bool rk, const Vec& x, const Vec& x1, const Vec* a, const Vec& tau, double h, double g0, double gh,
                double& s, Vec& xm) {
    if (!(g0 > 0.0) || gh > 0.0) return false;
    s = locate(rk, x, a, tau, h, g0, gh);
    if (a) from_acc(x, *a, s, xm); else flow(rk, x, tau, s, xm);
    return armed(xm);
  }
  // PlasticImpact.__call__ then Relabelling
  void reset(const Vec& xm, Vec& xp) {
    pin_calls::impulse_dynamics(m_, di_, conf(xm), vel(xm), icms_, icds_, 0.0, ist_);
    Vec xo(nq_ + nv_);
    xo.head(nq_) = xm.head(nq_);
    xo.tail(nv_) = di_.dq_after;
    xp.resize(nq_ + nv_);
    for (int i = 0; i < nq_ + nv_; ++i) xp[i] = xo[px_[i]];
  }
  // LeggedHybridSystem.reset_jacobian: (Delta(x-), D Delta = P D Omega)
  void reset_jacobian(const Vec& xm, Vec& xp, Mat& DD) {
    reset(xm, xp);
    di_.dvc_dq.setZero();  // stale between calls in Pinocchio 4.1 (impact.py)
    pin_calls::impulse_dynamics_derivatives(m_, di_, icms_, icds_, 0.0, ist_);
    Mat D = Mat::Identity(n_, n_);
    D.block(nv_, 0, nv_, nv_) = di_.ddq_dq;
    D.block(nv_, nv_, nv_, nv_) += di_.ddq_dv;
    DD.resize(n_, n_);
    for (int i = 0; i < n_; ++i) DD.row(i) = D.row(pdx_[i]);
  }
  // FootGuard.gradient: the z row of the swing frame's world-aligned Jacobian, zero on v
  void guard_gradient(const Vec& x, Vec& G) {
    Jf_.setZero();
    pin_calls::compute_frame_jacobian(m_, dg_, conf(x), sw_, pinocchio::LOCAL_WORLD_ALIGNED, Jf_);
    G = Vec::Zero(n_);
    G.head(nv_) = Jf_.row(2).transpose();
  }
  // stance derivatives after an accel() at the same state: Fv = [h da/dq, I + h da/dv], Fuv = h (da/dtau B)
  void derivs(double h, Mat& Fv, Mat& Fuv) {
    Fv.resize(nv_, n_);
    if (pin_) {
      pin_->derivs(px_last_, pt_last_, pa_, pdq_, pdv_, pdt_);
      Fv.leftCols(nv_) = h * pdq_;
      Fv.rightCols(nv_) = I_ + h * pdv_;
      Fuv = h * (pdt_ * B_);
      return;
    }
    pin_calls::constraint_dynamics_derivatives(m_, d_, cms_, cds_, st_);
    Fv.leftCols(nv_) = h * d_.ddq_dq;
    Fv.rightCols(nv_) = I_ + h * d_.ddq_dv;
    Fuv = h * (d_.ddq_dtau * B_);
  }
  // EulerFlow.jacobians (flat): (Phi, Phi_x, Phi_u, Phi_h)
  void flow_jacobians(const Vec& x, const Vec& tau, double h, Vec& xn, Mat& Fx, Mat& Fu, Vec& Fh) {
    Vec a = accel(x, tau);
    Mat Fv, Fuv;
    derivs(h, Fv, Fuv);
    Vec vn = x.tail(nv_) + h * a;
    Fx.resize(n_, n_);
    Fu.resize(n_, nu_);
    Fh.resize(n_);
    Fx.bottomRows(nv_) = Fv;
    Fx.topRows(nv_) = h * Fv;
    Fx.topLeftCorner(nv_, nv_) += I_;
    Fu.topRows(nv_) = h * Fuv;
    Fu.bottomRows(nv_) = Fuv;
    Fh.head(nv_) = vn + h * a;
    Fh.tail(nv_) = a;
    from_acc(x, a, h, xn);
  }
  // HybridDiscretization._substep_jacobians after its crossing test found an armed event at s
  void impact_step_jacobians(const Vec& x, const Vec& tau, double h, double s, Vec& x2, Mat& Fx, Mat& Fu) {
    Vec xm, F1s, xp, F2h, G;
    Mat F1x, F1u, F2x, F2u, DD;
    flow_jacobians(x, tau, s, xm, F1x, F1u, F1s);
    guard_gradient(xm, G);
    reset_jacobian(xm, xp, DD);
    last_xm_ = xm;
    last_xp_ = xp;
    flow_jacobians(xp, tau, h - s, x2, F2x, F2u, F2h);
    double den = G.dot(F1s);
    Eigen::RowVectorXd ds_dx = -(G.transpose() * F1x) / den;
    Eigen::RowVectorXd ds_du = -(G.transpose() * F1u) / den;
    Mat M = F2x * DD;
    Fx = M * (F1x + F1s * ds_dx) - F2h * ds_dx;
    Fu = M * (F1u + F1s * ds_du) + F2u - F2h * ds_du;
  }
  // HybridDiscretization._substep (values); appends (k, offset + s) on an impact
  void substep(bool rk, const Vec& x, const Vec& tau, double h, int k, double offset, Vec& out, bool record) {
    Vec x1, a;
    const Vec* pa = nullptr;
    if (!rk) {
      a = accel(x, tau);
      pa = &a;
      if (record) force_ = contact_force();
      from_acc(x, a, h, x1);
    } else {
      if (record) {
        accel(x, tau);
        force_ = contact_force();
      }
      rk4(x, tau, h, x1);
    }
    double s;
    Vec xm;
    if (!crossing(rk, x, x1, pa, tau, h, guard(x), guard(x1), s, xm)) {
      out = x1;
      return;
    }
    Vec xp;
    reset(xm, xp);
    events_.append(bp::make_tuple(k, offset + s));
    last_xm_ = xm;
    last_xp_ = xp;
    if (h - s > 0) flow(rk, xp, tau, h - s, out); else out = xp;
  }

  // The guard at X[k] (k = N: the last state); for k < N also the stance acceleration a under
  // tau[k] there, whose kinematics give the guard.
  double guard_at(Eigen::Index k, Eigen::Index N, const Vec& x, const Vec& t, Vec& a) {
    if (k < N) {
      a = accel(x, t);
      return stance_guard(x);
    }
    return guard(x);
  }

  // Semi-implicit Euler from x with the acceleration a, remembering the step (for a redo).
  void euler_advance(Vec& x, const Vec& a, const Vec& t, Vec& xprev, Vec& tprev) {
    xprev = x;
    tprev = t;
    x.tail(nv_) += dt_ * a;
    x.head(nq_) += dt_ * x.tail(nv_);
  }

  // ----------------------------------------------------------------- horizon sweeps
  // States X[1..N] from X[0] under tau (the fast rollout of discretization.py); returns the events
  bp::list rollout(Eigen::Ref<const RowMat> tau, Eigen::Ref<RowMat> X) {
    rollout_cost(tau, X, nullptr, 0.0);
    return events_;
  }

  // The rollout, and with a state cost its J (as StateCost's operator(), the same sums in the same
  // order), stopped as soon as dt times the running terms so far reaches `bound`: then J >= bound
  // whatever the rest (every term is >= 0, StateCost::nonnegative), and the return is +inf, X[k+1..N]
  // not written. A state X[k] enters the sum once it is final (after a redo of its step).
  double rollout_cost(const Eigen::Ref<const RowMat>& tau, Eigen::Ref<RowMat> X, StateCost* cost, double bound) {
    const Eigen::Index N = tau.rows();
    check(tau.cols() == nv_ && X.rows() == N + 1 && X.cols() == nq_ + nv_, "rollout: inconsistent shapes");
    events_ = bp::list();
    Vec x = X.row(0).transpose(), xprev, a(nv_), t(nv_), tprev(nv_);
    double g_prev = 0.0, run = 0.0, J = 0.0;
    bool have_prev = false;
    for (Eigen::Index k = 0; k <= N; ++k) {
      if (k < N) t = tau.row(k).transpose();
      double g = guard_at(k, N, x, t, a);
      if (have_prev && g_prev > 0.0 && g <= 0.0) {  // the previous step crossed the guard: redo it
        substep(false, xprev, tprev, dt_, (int)(k - 1), 0.0, x, false);
        X.row(k) = x.transpose();
        g = guard_at(k, N, x, t, a);
      }
      g_prev = g;
      have_prev = true;
      if (cost) {
        const double quad = cost->term(m_, X.row(k).data(), k == N);
        if (k < N) {
          run += quad;
          if (dt_ * run >= bound) return std::numeric_limits<double>::infinity();
        } else {
          J = dt_ * run + quad;
        }
      }
      if (k < N) {
        euler_advance(x, a, t, xprev, tprev);
        X.row(k + 1) = x.transpose();
      }
    }
    return std::isfinite(J) ? J : std::numeric_limits<double>::infinity();
  }

  // NVC's whole update on the open rollout of this model (algorithm_one, algorithm_one.hpp): from the
  // plan V (N, nu) and the state x0, each sensitivity a derivative sweep, its cost and gradient
  // (StateCost of `cost`, QuadraticCost.native_state_cost_args), the costates and p =
  // (F_u^T rho) / dt; each candidate a rollout and its cost, rejected early (exactly) when
  // early_rejection and the cost's terms are non-negative. The settings come from the euler module's
  // FeedbackNvcSettings (B must be this model's). Writes the kept plan into Vout (N, nu); returns a
  // FeedbackNvcResult; the events are those of the last rollout or sweep.
  FeedbackNvcResult nvc_update(const Eigen::Ref<const Vec>& x0, const Eigen::Ref<const RowMat>& V,
                               const FeedbackNvcSettings& s, const bp::tuple& cost, int beta_prev, double last_ratio,
                               bool early_rejection, Eigen::Ref<RowMat> Vout) {
    const Eigen::Index N = V.rows(), nu = V.cols();
    check(x0.size() == nq_ + nv_ && nu == nu_ && Vout.rows() == N && Vout.cols() == nu && N >= 1,
          "nvc_update: x0 (nx,), V and Vout (N, nu)");
    check(s.B.rows() == nv_ && s.B.cols() == nu_ && (s.B - B_).cwiseAbs().maxCoeff() == 0.0,
          "nvc_update: the settings' B must be this model's");
    check(beta_prev >= 0, "nvc_update: beta_prev >= 0");
    StateCost sc(m_, cost);
    OpenEvaluator ev(*this, sc, x0, N, early_rejection && sc.nonnegative());
    RowMat plan = V;
    const FeedbackNvcResult r = algorithm_one(ev, plan, s, beta_prev, last_ratio, ev.early);
    Vout = (r.status == kNonfinite) ? RowMat(V) : plan;
    return r;
  }

  // The open rollout of this model as algorithm_one's Evaluator.
  struct OpenEvaluator {
    OpenEvaluator(HybridSweeps& hs, StateCost& cost, const Eigen::Ref<const Vec>& x0, Eigen::Index N, bool early)
        : hs(hs), cost(cost), early(early), X(N + 1, hs.nq_ + hs.nv_), Xc(N + 1, hs.nq_ + hs.nv_), tau(N, hs.nv_),
          Fx(N * hs.n_, hs.n_), Fu(N * hs.n_, hs.nu_), G(N + 1, hs.n_), rho(N + 1, hs.n_), grad(N, hs.nu_) {
      X.row(0) = x0.transpose();
      Xc.row(0) = x0.transpose();
    }
    bool sensitivity(const RowMat& plan, bool first, double& J, RowMat& p) {
      tau.noalias() = plan * hs.B_.transpose();
      hs.sweep(tau, X, Fx, Fu);
      J = cost(hs.m_, X, hs.dt_, true, G);
      if (first) Jcur = J;
      if (!std::isfinite(J)) return false;
      costates_gradient(Fx, Fu, G, rho, p);
      p /= hs.dt_;
      return p.allFinite();
    }
    double candidate(const RowMat& trial, double bound) {
      tau.noalias() = trial * hs.B_.transpose();
      Jc = hs.rollout_cost(tau, Xc, &cost, early ? bound : std::numeric_limits<double>::infinity());
      return Jc;
    }
    void keep() {
      X.swap(Xc);
      Jcur = Jc;
    }
    double current_J() const { return Jcur; }
    HybridSweeps& hs;
    StateCost& cost;
    bool early;
    RowMat X, Xc, tau, Fx, Fu, G, rho, grad;
    double Jcur = 0.0, Jc = 0.0;
  };

  // States and step Jacobians (the fast rollout_jacobians of discretization.py); returns the events
  bp::list sweep(Eigen::Ref<const RowMat> tau, Eigen::Ref<RowMat> X, Eigen::Ref<RowMat> Fx, Eigen::Ref<RowMat> Fu) {
    const Eigen::Index N = tau.rows();
    check(tau.cols() == nv_ && X.rows() == N + 1 && X.cols() == nq_ + nv_, "sweep: inconsistent state shapes");
    check(Fx.rows() == N * n_ && Fx.cols() == n_ && Fu.rows() == N * n_ && Fu.cols() == nu_,
          "sweep: inconsistent Jacobian shapes");
    events_ = bp::list();
    Vec x = X.row(0).transpose(), xprev, a(nv_), t(nv_), tprev(nv_), x1, xm, x2;
    Mat Fv, Fuv, Fxe, Fue;
    double g_prev = 0.0;
    bool have_prev = false;
    for (Eigen::Index k = 0; k <= N; ++k) {
      if (k < N) t = tau.row(k).transpose();
      double g = guard_at(k, N, x, t, a);
      if (have_prev && g_prev > 0.0 && g <= 0.0) {
        // HybridDiscretization.step_jacobians of step k-1: the crossing test of _substep_jacobians
        Vec ap = accel(xprev, tprev);
        from_acc(xprev, ap, dt_, x1);
        double s;
        if (crossing(false, xprev, x1, &ap, tprev, dt_, guard(xprev), guard(x1), s, xm)) {
          events_.append(bp::make_tuple((int)(k - 1), s));
          impact_step_jacobians(xprev, tprev, dt_, s, x2, Fxe, Fue);
          x = x2;
          X.row(k) = x.transpose();
          Fx.middleRows((k - 1) * n_, n_) = Fxe;
          Fu.middleRows((k - 1) * n_, n_) = Fue;
        } else {
          x = x1;
          X.row(k) = x.transpose();
        }
        g = guard_at(k, N, x, t, a);
      }
      g_prev = g;
      have_prev = true;
      if (k < N) {
        euler_advance(x, a, t, xprev, tprev);
        X.row(k + 1) = x.transpose();
        derivs(dt_, Fv, Fuv);
        auto Fxk = Fx.middleRows(k * n_, n_);
        auto Fuk = Fu.middleRows(k * n_, n_);
        Fxk.bottomRows(nv_) = Fv;
        Fxk.topRows(nv_) = Fv * dt_;
        Fxk.topLeftCorner(nv_, nv_) += I_;
        Fuk.bottomRows(nv_) = Fuv;
        Fuk.topRows(nv_) = Fuv * dt_;
      }
    }
    return events_;
  }

  // One control step of `substeps` substeps of h = dt / substeps, Euler or RK4 (the plant):
  // (x', events [(0, t in the step)], stance force (3,) [N] at the start of the last substep)
  bp::tuple step(const Eigen::Ref<const Vec>& x0, const Eigen::Ref<const Vec>& tau, int substeps, bool rk) {
    check(x0.size() == nq_ + nv_ && tau.size() == nv_, "step: inconsistent shapes");
    check(substeps >= 1, "step: substeps must be >= 1");
    events_ = bp::list();
    const double h = dt_ / substeps;
    Vec x = x0, t = tau, xn;
    for (int j = 0; j < substeps; ++j) {
      substep(rk, x, t, h, 0, j * h, xn, true);
      x = xn;
    }
    return bp::make_tuple(x, events_, Vec(force_));
  }

  bp::object last_impact() const {
    if (last_xm_.size() == 0) return bp::object();
    return bp::make_tuple(last_xm_, last_xp_);
  }

 private:
  Model m_;
  Data d_, dg_, di_;
  std::vector<CModel> cms_, icms_;
  std::vector<CData> cds_, icds_;
  Settings st_, ist_;
  Mat B_;
  double dt_;
  pinocchio::FrameIndex sw_, stn_;
  double z0_, lead_;
  bool back_ = false;
  int nq_, nv_, n_, nu_;
  std::vector<int> px_, pdx_;
  Mat I_;
  pinocchio::Data::Matrix6x Jf_;
  Eigen::Vector3d force_ = Eigen::Vector3d::Zero();
  Vec last_xm_, last_xp_;
  bp::list events_;
  std::unique_ptr<PinnedStance> pin_;  // set_pinned: the stance on the pinned chain
  bool planar_ = false;                // set_pinned: the feet in closed form (use_planar_feet)
  PlanarToe sw_toe_, st_toe_;
  Vec q_buf_, v_buf_, dq_buf_;  // conf(), vel() and oplus()'s tangent step
  Vec px_last_, pt_last_, pa_;         // the state, tau and acceleration of its last accel()
  Mat pdq_, pdv_, pdt_;
};

BOOST_PYTHON_MODULE(_nvc_hybrid_sweeps) {
  eigenpy::enableEigenPy();
  eigenpy::enableEigenPySpecific<RowMat>();
  bp::class_<HybridSweeps, boost::noncopyable>(
      "HybridSweeps",
      bp::init<const Model&, const CModel&, const CModel&, const Settings&, const Settings&,
               const Eigen::Ref<const RowMat>&, double, int, int, double, double, const Eigen::Ref<const Vec>&,
               const Eigen::Ref<const Vec>&>(
          (bp::arg("model"), bp::arg("stance"), bp::arg("impact"), bp::arg("stance_settings"),
           bp::arg("impact_settings"), bp::arg("B"), bp::arg("dt"), bp::arg("swing_id"), bp::arg("stance_id"),
           bp::arg("ground"), bp::arg("min_lead"), bp::arg("perm_x"), bp::arg("perm_dx"))))
      .def("rollout", &HybridSweeps::rollout, (bp::arg("self"), bp::arg("tau"), bp::arg("X")))
      .def("sweep", &HybridSweeps::sweep, (bp::arg("self"), bp::arg("tau"), bp::arg("X"), bp::arg("Fx"), bp::arg("Fu")))
      .def("step", &HybridSweeps::step, (bp::arg("self"), bp::arg("x"), bp::arg("tau"), bp::arg("substeps"), bp::arg("rk4")))
      .def("last_impact", &HybridSweeps::last_impact, bp::arg("self"))
      .def("set_backward", &HybridSweeps::set_backward, (bp::arg("self"), bp::arg("on")))
      .def("nvc_update", &HybridSweeps::nvc_update,
           (bp::arg("self"), bp::arg("x0"), bp::arg("V"), bp::arg("settings"), bp::arg("cost"), bp::arg("beta_prev"),
            bp::arg("last_ratio"), bp::arg("early_rejection"), bp::arg("Vout")))
      .def("planar_feet", &HybridSweeps::planar_feet, bp::arg("self"))
      .def("set_pinned", &HybridSweeps::set_pinned, (bp::arg("self"), bp::arg("chain"), bp::arg("leg"), bp::arg("step") = 0, bp::arg("jac") = 0));
}
