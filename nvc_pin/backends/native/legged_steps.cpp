// Compiled steps of nvc_pin's legged discretization (ScheduledContactEuler of
// nvc_pin/systems/legged/discretization.py, with ContactModes of contact.py): one C++ loop over a horizon
// instead of one Python call per step.
//
// Step k of the horizon runs in the contact set (mode) of knot k of the schedule:
//   v+ = impulseDynamics(q, v)        at a touchdown knot (plastic, r = 0),
//   a  = constraintDynamics(q, v+, B u)  with the mode's feet held (aba when none is),
//   v' = v+ + dt a,  q' = q (+) dt v',
// and its Jacobians on the free-flyer's tangent space: the Euler step's (dIntegrate) times the
// impulse's [[I, 0], [dv+/dq, dv+/dv-]]; the contact forces lambda and their Jacobians come with them.
// It mirrors the Python twin operation for operation (the same Pinocchio calls on one Data per mode,
// the same products), so states agree to rounding (tested in tests/test_legged_compiled.py).
//
// Each mode's constraint models (their anchors joint2_placement and Baumgarte gains), constraint data
// and pin.Data are ContactModes' own, held by reference (set_mode); the schedule is sent by set_schedule.
// Pinocchio is called through pin_calls.hpp only (its instantiations are compiled once elsewhere).
// Arrays are C-contiguous numpy arrays: X (N+1, nq+nv), U (N, nu), F (N, 3 nfeet),
// Fx (N*2nv, 2nv), Fu (N*2nv, nu), Lx (N*3nfeet, 2nv), Lu (N*3nfeet, nu).
#include "common.hpp"
#include "pin_calls.hpp"

#include <algorithm>
#include <map>
#include <memory>
#include <vector>

using CModel = pinocchio::RigidConstraintModel;
using CData = pinocchio::RigidConstraintData;

// The workspace of one contact set, the Python twin's own (ContactModes' _Mode): its feet (ascending),
// constraint models and data, and pin.Data, held by reference (`owner` keeps the Python objects alive), so
// that the anchors and gains the Python side writes into the models are those the steps see.
struct ContactMode {
  std::vector<int> feet;
  pin_calls::CModels* cms;
  pin_calls::CDatas* cds;
  Data* d;
  bp::object owner;
};

// C (+)= A B, and y = A x with A (rows, cols) row-major at a: the module's only matrix products, so that
// Eigen instantiates one product kernel (each product expression of its own costs seconds of compile time).
__attribute__((noinline)) static void product(const Eigen::Ref<const Mat>& A, const Eigen::Ref<const Mat>& B,
                                              Eigen::Ref<Mat> C, bool accumulate = false) {
  if (!accumulate) C.setZero();
  C.noalias() += A * B;
}
static void row_major_times(const double* a, Eigen::Index rows, Eigen::Index cols, const double* x, double* y) {
  for (Eigen::Index i = 0; i < rows; ++i) {
    double sum = 0.0;
    for (Eigen::Index j = 0; j < cols; ++j) sum += a[i * cols + j] * x[j];
    y[i] = sum;
  }
}

class LeggedSteps {
 public:
  LeggedSteps(const Model& model, const Eigen::Ref<const RowMat>& B, double dt, int nfeet,
              const pinocchio::ProximalSettings& settings)
      : m_(model), B_(B), Brow_(B), dt_(dt), nfeet_(nfeet), st_(settings) {  // model: kept alive by Python
    nq_ = m_.nq;
    nv_ = m_.nv;
    n_ = 2 * nv_;
    nu_ = B_.cols();
    check(B_.rows() == nv_, "LeggedSteps: B must be (nv, nu)");
    check(nfeet_ >= 1 && nfeet_ <= 30, "LeggedSteps: nfeet must be in 1..30");
    check(dt_ > 0.0, "LeggedSteps: dt must be positive");
    q_.resize(nq_);
    v_.resize(nv_);
    vn_.resize(nv_);
    dq_.resize(nv_);
    qn_.resize(nq_);
    tau_.resize(nv_);
    dx_.resize(n_);
    raw_.resize(nu_);
    I_ = Mat::Identity(nv_, nv_);
    Jq_ = Mat::Zero(nv_, nv_);  // dIntegrate writes into matrices of their size
    Jv_ = Mat::Zero(nv_, nv_);
  }

  // Mode `mask` (bit i: foot i down) is the workspace of the constraint models `cmodels`
  // (StdVec_RigidConstraintModel, one per foot down, in the feet's order), their `cdatas` and `data`
  // (pin.Data, initConstraintDynamics done), held by reference.
  void set_mode(int mask, bp::object cmodels, bp::object cdatas, bp::object data) {
    check(mask >= 0 && mask < (1 << nfeet_), "set_mode: mask out of range");
    auto mode = std::make_unique<ContactMode>();
    for (int i = 0; i < nfeet_; ++i)
      if (mask & (1 << i)) mode->feet.push_back(i);
    mode->cms = &bp::extract<pin_calls::CModels&>(cmodels)();
    mode->cds = &bp::extract<pin_calls::CDatas&>(cdatas)();
    mode->d = &bp::extract<Data&>(data)();
    mode->owner = bp::make_tuple(cmodels, cdatas, data);
    check(mode->cms->size() == mode->feet.size() && mode->cds->size() == mode->feet.size(),
          "set_mode: one constraint model and data per foot down");
    modes_[mask] = std::move(mode);
  }

  // The horizon's schedule: the mode mask and touchdown flag (bool) of each knot (two sequences of N+1).
  void set_schedule(bp::object masks, bp::object touchdown) {
    const int n = (int)bp::len(masks);
    check(n >= 1 && (int)bp::len(touchdown) == n, "set_schedule: masks and touchdown (N+1,)");
    masks_.assign(n, 0);
    touchdown_.assign(n, 0);
    for (int k = 0; k < n; ++k) {
      masks_[k] = bp::extract<int>(masks[k]);
      touchdown_[k] = bp::extract<bool>(touchdown[k]) ? 1 : 0;
      check(modes_.count(masks_[k]) == 1, "set_schedule: a knot's mode was not sent (set_mode)");
    }
  }

  // Open-loop states X[1..N] from X[0] under U (N, nu), and each step's contact forces F (N, 3 nfeet).
  void rollout(const Eigen::Ref<const RowMat>& U, Eigen::Ref<RowMat> X, Eigen::Ref<RowMat> F) {
    const Eigen::Index N = U.rows();
    check_shapes(N, U, X, F);
    for (Eigen::Index k = 0; k < N; ++k) {
      row_major_times(Brow_.data(), nv_, nu_, U.row(k).data(), tau_.data());
      step(k, X.row(k), X.row(k + 1), F.row(k));
    }
  }

  // The pre-stabilised rollout of FeedbackRollout (nvc_pin/control/feedback_rollout.py):
  //   U_k = clip(V_k + K_k (X_k (-) Xbar_k), lo, hi),  X_{k+1} = step_k(X_k, U_k),
  // x (-) xbar = (difference(qbar, q), v - vbar); S_k = 1 where U_k was not clipped. Writes X[1..N], U, S, F.
  void feedback_rollout(const Eigen::Ref<const RowMat>& V, const Eigen::Ref<const RowMat>& K,
                        const Eigen::Ref<const RowMat>& Xbar, const Eigen::Ref<const Vec>& lo,
                        const Eigen::Ref<const Vec>& hi, Eigen::Ref<RowMat> X, Eigen::Ref<RowMat> U,
                        Eigen::Ref<RowMat> S, Eigen::Ref<RowMat> F) {
    const Eigen::Index N = V.rows();
    check_shapes(N, V, X, F);
    check(K.rows() == N * nu_ && K.cols() == n_ && Xbar.rows() >= N && Xbar.cols() == nq_ + nv_,
          "feedback_rollout: K (N*nu, 2nv), Xbar (N+1, nx)");
    check(K.outerStride() == K.cols() && Brow_.size() == nv_ * nu_, "feedback_rollout: K must be C-contiguous");
    check(U.rows() == N && U.cols() == nu_ && S.rows() == N && S.cols() == nu_ && lo.size() == nu_ &&
              hi.size() == nu_, "feedback_rollout: U, S (N, nu), lo and hi (nu,)");
    for (Eigen::Index k = 0; k < N; ++k) {
      qbar_ = Xbar.row(k).head(nq_).transpose();
      q_ = X.row(k).head(nq_).transpose();
      pin_calls::difference(m_, qbar_, q_, dq_);
      dx_.head(nv_) = dq_;
      dx_.tail(nv_) = X.row(k).tail(nv_).transpose() - Xbar.row(k).tail(nv_).transpose();
      row_major_times(K.row(k * nu_).data(), nu_, n_, dx_.data(), raw_.data());
      for (Eigen::Index i = 0; i < nu_; ++i) {
        const double r = V(k, i) + raw_[i];
        const double u = std::min(std::max(r, lo[i]), hi[i]);
        U(k, i) = u;
        S(k, i) = u == r ? 1.0 : 0.0;
      }
      row_major_times(Brow_.data(), nv_, nu_, U.row(k).data(), tau_.data());
      step(k, X.row(k), X.row(k + 1), F.row(k));
    }
  }

  // Step Jacobians along (X, U): Fx, Fu of each step, its forces F and their Jacobians Lx, Lu (the rows
  // of a foot in the air are 0). chain: X[1..N] are written, the rollout from X[0] (rollout_jacobians);
  // else each step is taken at the given X[k], and the return says whether X is the rollout of U
  // (every step lands on X[k+1] bit for bit).
  bool sweep(const Eigen::Ref<const RowMat>& U, Eigen::Ref<RowMat> X, Eigen::Ref<RowMat> Fx, Eigen::Ref<RowMat> Fu,
             Eigen::Ref<RowMat> F, Eigen::Ref<RowMat> Lx, Eigen::Ref<RowMat> Lu, bool chain) {
    const Eigen::Index N = U.rows();
    const int nc = 3 * nfeet_;
    check_shapes(N, U, X, F);
    check(Fx.rows() == N * n_ && Fx.cols() == n_ && Fu.rows() == N * n_ && Fu.cols() == nu_,
          "sweep: Fx (N*2nv, 2nv), Fu (N*2nv, nu)");
    check(Lx.rows() == N * nc && Lx.cols() == n_ && Lu.rows() == N * nc && Lu.cols() == nu_,
          "sweep: Lx (N*3nfeet, 2nv), Lu (N*3nfeet, nu)");
    bool same = true;
    xn_.resize(nq_ + nv_);
    for (Eigen::Index k = 0; k < N; ++k) {
      row_major_times(Brow_.data(), nv_, nu_, U.row(k).data(), tau_.data());
      linearize(k, X.row(k), Fx.middleRows(k * n_, n_), Fu.middleRows(k * n_, n_), F.row(k),
                Lx.middleRows(k * nc, nc), Lu.middleRows(k * nc, nc));
      if (chain) {
        X.row(k + 1) = xn_.transpose();
      } else {
        for (Eigen::Index i = 0; i < nq_ + nv_; ++i) same = same && xn_[i] == X(k + 1, i);
      }
    }
    return same;
  }

 private:
  template <class A, class B2, class C>
  void check_shapes(Eigen::Index N, const A& U, const B2& X, const C& F) const {
    check(U.cols() == nu_, "legged steps: controls must be (N, nu)");
    check(X.rows() == N + 1 && X.cols() == nq_ + nv_, "legged steps: X must be (N+1, nq+nv)");
    check(F.rows() == N && F.cols() == 3 * nfeet_, "legged steps: F must be (N, 3 nfeet)");
    check(masks_.size() >= 1, "legged steps: no schedule (set_schedule)");
  }

  // the knot of step k (ScheduledContactEuler._knot: the schedule's last beyond it) and its mode
  Eigen::Index knot(Eigen::Index k) const { return std::min<Eigen::Index>(k, (Eigen::Index)masks_.size() - 1); }
  ContactMode& mode_of(Eigen::Index k) { return *modes_.at(masks_[knot(k)]); }

  // v_ <- the velocity after step k's touchdown impulse, if it has one
  void impulse(Eigen::Index k, ContactMode& md) {
    if (touchdown_[knot(k)]) v_ = pin_calls::impulse_dynamics(m_, *md.d, q_, v_, *md.cms, *md.cds, 0.0, st_);
  }

  // the contact forces (3 nfeet) of the mode's last stance solve
  template <class Row>
  void forces(const ContactMode& md, Row f) const {
    f.setZero();
    for (std::size_t j = 0; j < md.feet.size(); ++j)
      f.segment(3 * md.feet[j], 3) = md.d->lambda_c.segment(3 * j, 3).transpose();
  }

  // ScheduledContactEuler.step_at from x under tau_: x_next and the forces f
  template <class In, class Out, class Row>
  void step(Eigen::Index k, const In& x, Out x_next, Row f) {
    ContactMode& md = mode_of(k);
    q_ = x.head(nq_).transpose();
    v_ = x.tail(nv_).transpose();
    impulse(k, md);
    const Vec& a = md.feet.empty() ? pin_calls::aba(m_, *md.d, q_, v_, tau_)
                                   : pin_calls::constraint_dynamics(m_, *md.d, q_, v_, tau_, *md.cms, *md.cds, st_);
    vn_ = v_ + dt_ * a;
    forces(md, f);
    dq_ = dt_ * vn_;
    pin_calls::integrate(m_, q_, dq_, qn_);
    x_next.head(nq_) = qn_.transpose();
    x_next.tail(nv_) = vn_.transpose();
  }

  // ScheduledContactEuler.step_jacobians_at and force_jacobians_at from x under tau_ (x' in xn_)
  template <class In, class BX, class BU, class Row, class LX, class LU>
  void linearize(Eigen::Index k, const In& x, BX Fx, BU Fu, Row f, LX Lx, LU Lu) {
    ContactMode& md = mode_of(k);
    Data& d = *md.d;
    q_ = x.head(nq_).transpose();
    v_ = x.tail(nv_).transpose();
    const bool td = touchdown_[knot(k)] != 0;
    if (td) {  // v+ and D = [[I, 0], [dv+/dq, dv+/dv-]] (ContactModes.impulse_derivatives)
      v_ = pin_calls::impulse_dynamics(m_, d, q_, v_, *md.cms, *md.cds, 0.0, st_);
      d.dvc_dq.setZero();  // Pinocchio 4.1 accumulates into it across calls (docs/PITFALLS.md)
      pin_calls::impulse_dynamics_derivatives(m_, d, *md.cms, *md.cds, 0.0, st_);
      dvq_ = d.ddq_dq;
      dvv_ = I_ + d.ddq_dv;
    }
    stance_derivatives(md);
    vn_ = v_ + dt_ * a_;
    dq_ = dt_ * vn_;
    pin_calls::d_integrate(m_, q_, dq_, Jq_, pinocchio::ARG0);
    pin_calls::d_integrate(m_, q_, dq_, Jv_, pinocchio::ARG1);
    // v' rows [dt da/dq, I + dt da/dv], dt da/dtau B; q' rows dt Jv (v' rows), plus Jq
    E_.resize(nv_, n_);
    E_.leftCols(nv_) = dt_ * daq_;
    E_.rightCols(nv_) = I_ + dt_ * dav_;
    scaled_ = dt_ * dat_;
    Eu_.resize(nv_, nu_);
    product(scaled_, B_, Eu_);
    dtJv_ = dt_ * Jv_;
    G_.resize(n_, n_);
    G_.bottomRows(nv_) = E_;
    product(dtJv_, E_, G_.topRows(nv_));
    G_.topLeftCorner(nv_, nv_) += Jq_;
    Gu_.resize(n_, nu_);
    product(dtJv_, Eu_, Gu_.topRows(nv_));
    Gu_.bottomRows(nv_) = Eu_;
    const int nc = 3 * (int)md.feet.size();
    Lraw_.resize(nc, n_);
    Lraw_.leftCols(nv_) = dlq_;
    Lraw_.rightCols(nv_) = dlv_;
    if (td) {  // times D: the first block column gains (.)_v dv+/dq, the second becomes (.)_v dv+/dv-
      Gd_ = G_;
      product(G_.rightCols(nv_), dvq_, Gd_.leftCols(nv_), true);
      product(G_.rightCols(nv_), dvv_, Gd_.rightCols(nv_));
      Fx = Gd_;
      Ltmp_ = Lraw_;
      product(Ltmp_.rightCols(nv_), dvq_, Lraw_.leftCols(nv_), true);
      product(Ltmp_.rightCols(nv_), dvv_, Lraw_.rightCols(nv_));
    } else {
      Fx = G_;
    }
    Fu = Gu_;
    Lx.setZero();
    Lu.setZero();
    f.setZero();
    Lu_.resize(nc, nu_);
    product(dlt_, B_, Lu_);
    for (std::size_t j = 0; j < md.feet.size(); ++j) {
      const int r = 3 * md.feet[j];
      f.segment(r, 3) = lam_.segment(3 * j, 3).transpose();
      Lx.middleRows(r, 3) = Lraw_.middleRows(3 * j, 3);
      Lu.middleRows(r, 3) = Lu_.middleRows(3 * j, 3);
    }
    pin_calls::integrate(m_, q_, dq_, qn_);
    xn_.head(nq_) = qn_;
    xn_.tail(nv_) = vn_;
  }

  // ContactModes.derivatives at (q_, v_, tau_): a_, da/d(q, v, tau), lambda and its derivatives
  void stance_derivatives(ContactMode& md) {
    Data& d = *md.d;
    if (md.feet.empty()) {
      pin_calls::aba_derivatives(m_, d, q_, v_, tau_);
      a_ = d.ddq;
      daq_ = d.ddq_dq;
      dav_ = d.ddq_dv;
      dat_ = d.Minv;
      dat_.triangularView<Eigen::StrictlyLower>() = dat_.transpose().eval();  // the C++ Minv is upper only
      lam_.resize(0);
      dlq_.resize(0, nv_);
      dlv_.resize(0, nv_);
      dlt_.resize(0, nv_);
      return;
    }
    a_ = pin_calls::constraint_dynamics(m_, d, q_, v_, tau_, *md.cms, *md.cds, st_);
    lam_ = d.lambda_c;
    pin_calls::constraint_dynamics_derivatives(m_, d, *md.cms, *md.cds, st_);
    daq_ = d.ddq_dq;
    dav_ = d.ddq_dv;
    dat_ = d.ddq_dtau;
    dlq_ = d.dlambda_dq;
    dlv_ = d.dlambda_dv;
    dlt_ = d.dlambda_dtau;
  }

  const Model& m_;
  Mat B_;
  RowMat Brow_;  // B, row-major: tau = B u by row_major_times
  double dt_;
  int nfeet_, nq_, nv_, n_, nu_;
  pinocchio::ProximalSettings st_;
  std::map<int, std::unique_ptr<ContactMode>> modes_;
  std::vector<int> masks_, touchdown_;
  Vec q_, v_, vn_, dq_, qn_, qbar_, tau_, dx_, raw_, a_, lam_, xn_;  // scratch: sized once
  Mat I_, dvq_, dvv_, daq_, dav_, dat_, dlq_, dlv_, dlt_, Jq_, Jv_, dtJv_, scaled_, E_, Eu_, G_, Gu_, Gd_, Lraw_,
      Ltmp_, Lu_;
};

BOOST_PYTHON_MODULE(_nvc_legged_steps) {
  eigenpy::enableEigenPy();
  eigenpy::enableEigenPySpecific<RowMat>();
  bp::class_<LeggedSteps, boost::noncopyable>(
      "LeggedSteps",
      bp::init<const Model&, const Eigen::Ref<const RowMat>&, double, int, const pinocchio::ProximalSettings&>(
          (bp::arg("model"), bp::arg("B"), bp::arg("dt"), bp::arg("nfeet"), bp::arg("settings")))
          [bp::with_custodian_and_ward<1, 2>()])
      .def("set_mode", &LeggedSteps::set_mode,
           (bp::arg("self"), bp::arg("mask"), bp::arg("cmodels"), bp::arg("cdatas"), bp::arg("data")))
      .def("set_schedule", &LeggedSteps::set_schedule, (bp::arg("self"), bp::arg("masks"), bp::arg("touchdown")))
      .def("rollout", &LeggedSteps::rollout, (bp::arg("self"), bp::arg("U"), bp::arg("X"), bp::arg("F")))
      .def("feedback_rollout", &LeggedSteps::feedback_rollout,
           (bp::arg("self"), bp::arg("V"), bp::arg("K"), bp::arg("Xbar"), bp::arg("lo"), bp::arg("hi"), bp::arg("X"),
            bp::arg("U"), bp::arg("S"), bp::arg("F")))
      .def("sweep", &LeggedSteps::sweep,
           (bp::arg("self"), bp::arg("U"), bp::arg("X"), bp::arg("Fx"), bp::arg("Fu"), bp::arg("F"), bp::arg("Lx"),
            bp::arg("Lu"), bp::arg("chain")));
}
