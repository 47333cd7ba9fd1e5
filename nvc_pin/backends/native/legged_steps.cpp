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
//
// Threads: a Jacobian sweep at given states (chain == false) has independent steps, so it runs them on
// `threads` threads (set_threads, default 2): the calling thread and one std::thread for each other, all
// joined before the call returns. Thread t takes knot t, then the next knot not yet taken (a shared
// counter) until none is left, so that a thread slowed by a touchdown's knots, a busy core or its late
// start takes fewer. Thread t works in scratch t (the step's vectors and matrices, sized once, and its
// own ProximalSettings, which the solves write their residuals into) and in its own Data and constraint
// data per mode: thread 0 in ContactModes' own, thread t >= 1 in copies made once by set_mode (and
// set_threads) from the model and the mode's constraint models, as ContactModes makes its own (a
// copy-constructed pin.Data crashed the sweep). The constraint models stay the modes' own for every
// thread (read only), so the anchors and gains the Python side writes reach all of them. A step's
// results do not depend on what its Data held before (dvc_dq cleared, see linearize), so they are those
// of the one-thread loop bit for bit, whichever thread takes the knot (tested). The threads call no
// Python: the argument checks run before they start, and an exception inside one is carried to the
// calling thread and raised after the join. Rollouts (each step needs the one before) and a chained
// sweep run on the calling thread alone. After a threaded sweep a mode's own Data holds the last knot
// that thread 0 took in it, not necessarily the mode's last knot.
//
// differences / difference_jacobians: the free-flyer's q (-) q_ref and d(q (-) qbar)/dq of many states,
// for the cost and the costates.
//
// Pinocchio is called through pin_calls.hpp only (its instantiations are compiled once elsewhere).
// Arrays are C-contiguous numpy arrays: X (N+1, nq+nv), U (N, nu), F (N, 3 nfeet),
// Fx (N*2nv, 2nv), Fu (N*2nv, nu), Lx (N*3nfeet, 2nv), Lu (N*3nfeet, nu).
#include "common.hpp"
#include "pin_calls.hpp"

#include <algorithm>
#include <atomic>
#include <exception>
#include <map>
#include <memory>
#include <thread>
#include <vector>

using CModel = pinocchio::RigidConstraintModel;
using CData = pinocchio::RigidConstraintData;

// A thread's own constraint data and pin.Data of one mode (threads 1, 2, ...), made from the model and
// the mode's constraint models as ContactModes makes its own (initConstraintDynamics done).
struct DataCopy {
  DataCopy(const Model& m, const pin_calls::CModels& cms) : d(m) {
    cds.reserve(cms.size());
    for (const CModel& cm : cms) cds.emplace_back(cm);
    pin_calls::init_constraint_dynamics(m, d, cms, cds);
  }
  Data d;
  pin_calls::CDatas cds;
};

// The workspace of one contact set, the Python twin's own (ContactModes' _Mode): its feet (ascending),
// constraint models and data, and pin.Data, held by reference (`owner` keeps the Python objects alive), so
// that the anchors and gains the Python side writes into the models are those the steps see; and the
// other threads' copies of the data (copies[t - 1]: thread t's).
struct ContactMode {
  std::vector<int> feet;
  pin_calls::CModels* cms;
  pin_calls::CDatas* cds;
  Data* d;
  bp::object owner;
  std::vector<std::unique_ptr<DataCopy>> copies;

  Data& data(int t) { return t == 0 ? *d : copies[t - 1]->d; }
  pin_calls::CDatas& cdatas(int t) { return t == 0 ? *cds : copies[t - 1]->cds; }
};

// One thread's scratch of the steps, sized once: vectors of nq or nv, the step's matrices, and the force
// rows at the largest contact set (ncmax = 3 nfeet rows; a mode of nc rows uses the top nc).
struct Scratch {
  Scratch(int nq, int nv, int nu, int ncmax, const pin_calls::Settings& settings) : st(settings) {
    const int n = 2 * nv;
    for (Vec* x : {&q, &qn, &qbar}) x->setZero(nq);
    for (Vec* x : {&v, &vn, &dq, &tau, &a}) x->setZero(nv);
    dx.setZero(n);
    raw.setZero(nu);
    lam.setZero(ncmax);
    xn.setZero(nq + nv);
    for (Mat* x : {&dvq, &dvv, &daq, &dav, &dat, &Jq, &Jv, &Jd, &dtJv, &scaled}) x->setZero(nv, nv);
    for (Mat* x : {&dlq, &dlv, &dlt}) x->setZero(ncmax, nv);
    E.setZero(nv, n);
    Eu.setZero(nv, nu);
    for (Mat* x : {&G, &Gd}) x->setZero(n, n);
    Gu.setZero(n, nu);
    for (Mat* x : {&Lraw, &Ltmp}) x->setZero(ncmax, n);
    Lu.setZero(ncmax, nu);
  }
  // configuration and velocity, post-impulse and next ones; tau = B u; x' of the step
  Vec q, v, vn, dq, qn, qbar, tau, dx, raw, a, lam, xn;
  // dv+/dq, dv+/dv-; da/d(q, v, tau), dlambda/d(q, v, tau); dIntegrate's, dDifference's; the step's blocks
  Mat dvq, dvv, daq, dav, dat, dlq, dlv, dlt, Jq, Jv, Jd, dtJv, scaled, E, Eu, G, Gu, Gd, Lraw, Ltmp, Lu;
  // the solves' settings: written by them (iterations, residuals), so one per thread
  pin_calls::Settings st;
};

// The threads started by a sweep, joined whenever it leaves (a return or an exception).
struct Workers {
  std::vector<std::thread> threads;
  ~Workers() {
    for (std::thread& t : threads)
      if (t.joinable()) t.join();
  }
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
    I_ = Mat::Identity(nv_, nv_);
    const unsigned cores = std::thread::hardware_concurrency();  // 0: unknown
    set_threads(cores == 1 ? 1 : 2);
  }

  // Mode `mask` (bit i: foot i down) is the workspace of the constraint models `cmodels`
  // (StdVec_RigidConstraintModel, one per foot down, in the feet's order), their `cdatas` and `data`
  // (pin.Data, initConstraintDynamics done), held by reference; the other threads get copies of the data.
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
    copy_data(*mode);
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

  // The threads of a sweep at given states (n >= 1; 1: the calling thread alone): a scratch and a copy of
  // every mode's data for each (made once: fewer threads keep them for later).
  void set_threads(int n) {
    check(n >= 1 && n <= 64, "set_threads: n must be in 1..64");
    threads_ = n;
    while ((int)scratch_.size() < n) scratch_.push_back(std::make_unique<Scratch>(nq_, nv_, nu_, 3 * nfeet_, st_));
    for (auto& kv : modes_) copy_data(*kv.second);
  }
  int threads() const { return threads_; }
  // how many knots each thread took in the last sweep (one entry per thread it ran on)
  bp::list last_shares() const {
    bp::list out;
    for (int c : taken_) out.append(c);
    return out;
  }

  // Open-loop states X[1..N] from X[0] under U (N, nu), and each step's contact forces F (N, 3 nfeet).
  void rollout(const Eigen::Ref<const RowMat>& U, Eigen::Ref<RowMat> X, Eigen::Ref<RowMat> F) {
    const Eigen::Index N = U.rows();
    check_shapes(N, U, X, F);
    Scratch& s = *scratch_[0];
    for (Eigen::Index k = 0; k < N; ++k) {
      row_major_times(Brow_.data(), nv_, nu_, U.row(k).data(), s.tau.data());
      step(s, k, X.row(k), X.row(k + 1), F.row(k));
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
    Scratch& s = *scratch_[0];
    for (Eigen::Index k = 0; k < N; ++k) {
      s.qbar = Xbar.row(k).head(nq_).transpose();
      s.q = X.row(k).head(nq_).transpose();
      pin_calls::difference(m_, s.qbar, s.q, s.dq);
      s.dx.head(nv_) = s.dq;
      s.dx.tail(nv_) = X.row(k).tail(nv_).transpose() - Xbar.row(k).tail(nv_).transpose();
      row_major_times(K.row(k * nu_).data(), nu_, n_, s.dx.data(), s.raw.data());
      for (Eigen::Index i = 0; i < nu_; ++i) {
        const double r = V(k, i) + s.raw[i];
        const double u = std::min(std::max(r, lo[i]), hi[i]);
        U(k, i) = u;
        S(k, i) = u == r ? 1.0 : 0.0;
      }
      row_major_times(Brow_.data(), nv_, nu_, U.row(k).data(), s.tau.data());
      step(s, k, X.row(k), X.row(k + 1), F.row(k));
    }
  }

  // Step Jacobians along (X, U): Fx, Fu of each step, its forces F and their Jacobians Lx, Lu (the rows
  // of a foot in the air are 0). chain: X[1..N] are written, the rollout from X[0] (rollout_jacobians),
  // on the calling thread; else each step is taken at the given X[k], the knots split over the threads,
  // and the return says whether X is the rollout of U (every step lands on X[k+1] bit for bit).
  bool sweep(const Eigen::Ref<const RowMat>& U, Eigen::Ref<RowMat> X, Eigen::Ref<RowMat> Fx, Eigen::Ref<RowMat> Fu,
             Eigen::Ref<RowMat> F, Eigen::Ref<RowMat> Lx, Eigen::Ref<RowMat> Lu, bool chain) {
    const Eigen::Index N = U.rows();
    const int nc = 3 * nfeet_;
    check_shapes(N, U, X, F);
    check(Fx.rows() == N * n_ && Fx.cols() == n_ && Fu.rows() == N * n_ && Fu.cols() == nu_,
          "sweep: Fx (N*2nv, 2nv), Fu (N*2nv, nu)");
    check(Lx.rows() == N * nc && Lx.cols() == n_ && Lu.rows() == N * nc && Lu.cols() == nu_,
          "sweep: Lx (N*3nfeet, 2nv), Lu (N*3nfeet, nu)");
    // knots [k0, k1) by thread t, in scratch t and its data; whether they land on X (chain: writes X)
    auto knots = [&](int t, Eigen::Index k0, Eigen::Index k1) {
      Scratch& s = *scratch_[t];
      bool same = true;
      for (Eigen::Index k = k0; k < k1; ++k) {
        row_major_times(Brow_.data(), nv_, nu_, U.row(k).data(), s.tau.data());
        linearize(s, t, k, X.row(k), Fx.middleRows(k * n_, n_), Fu.middleRows(k * n_, n_), F.row(k),
                  Lx.middleRows(k * nc, nc), Lu.middleRows(k * nc, nc));
        if (chain) {
          X.row(k + 1) = s.xn.transpose();
        } else {
          for (Eigen::Index i = 0; i < nq_ + nv_; ++i) same = same && s.xn[i] == X(k + 1, i);
        }
      }
      return same;
    };
    const int T = chain ? 1 : (int)std::min<Eigen::Index>(threads_, std::max<Eigen::Index>(N, 1));
    taken_.assign(T, 0);
    if (T == 1) {
      taken_[0] = (int)N;
      return knots(0, 0, N);
    }
    // thread t takes knot t (T <= N), then the next knot not taken (a shared counter) until none is left,
    // so that a slower thread (a touchdown's knots, a busy core, a late start) takes fewer, and every
    // thread takes one; an exception stops the others
    std::atomic<Eigen::Index> next{T};
    std::vector<char> same(T, 1);
    std::vector<std::exception_ptr> error(T);
    auto run = [&](int t) {
      try {
        bool all = true;
        int count = 0;
        for (Eigen::Index k = t; k < N; k = next++, ++count) all = knots(t, k, k + 1) && all;
        same[t] = all;
        taken_[t] = count;
      } catch (...) {
        error[t] = std::current_exception();
        next = N;
      }
    };
    {
      Workers workers;  // joined at the end of this block, also when starting one throws
      for (int t = 1; t < T; ++t) workers.threads.emplace_back(run, t);
      run(0);
    }
    for (const auto& e : error)
      if (e) std::rethrow_exception(e);
    return std::all_of(same.begin(), same.end(), [](char c) { return c != 0; });
  }

  // E[k] = X[k] (-) Xref[k] on the tangent space: (difference(qref_k, q_k), v_k - vref_k), K rows;
  // Xref, X (K, nq+nv), E (K, 2nv).
  void differences(const Eigen::Ref<const RowMat>& Xref, const Eigen::Ref<const RowMat>& X, Eigen::Ref<RowMat> E) {
    check(Xref.cols() == nq_ + nv_ && X.cols() == nq_ + nv_ && X.rows() == Xref.rows(),
          "differences: Xref and X must be (K, nq+nv)");
    check(E.rows() == X.rows() && E.cols() == n_, "differences: E must be (K, 2nv)");
    Scratch& s = *scratch_[0];
    for (Eigen::Index k = 0; k < X.rows(); ++k) {
      s.qbar = Xref.row(k).head(nq_).transpose();
      s.q = X.row(k).head(nq_).transpose();
      pin_calls::difference(m_, s.qbar, s.q, s.dq);
      E.row(k).head(nv_) = s.dq.transpose();
      E.row(k).tail(nv_) = X.row(k).tail(nv_) - Xref.row(k).tail(nv_);
    }
  }

  // Block k of J (K*nv, nv) = d(q_k (-) qbar_k)/dq_k = dDifference(qbar_k, q_k, ARG1); Xbar, X (K, nq+nv).
  void difference_jacobians(const Eigen::Ref<const RowMat>& Xbar, const Eigen::Ref<const RowMat>& X,
                            Eigen::Ref<RowMat> J) {
    check(Xbar.cols() == nq_ + nv_ && X.cols() == nq_ + nv_ && X.rows() == Xbar.rows(),
          "difference_jacobians: Xbar and X must be (K, nq+nv)");
    check(J.rows() == X.rows() * nv_ && J.cols() == nv_, "difference_jacobians: J must be (K*nv, nv)");
    Scratch& s = *scratch_[0];
    for (Eigen::Index k = 0; k < X.rows(); ++k) {
      s.qbar = Xbar.row(k).head(nq_).transpose();
      s.q = X.row(k).head(nq_).transpose();
      pin_calls::d_difference(m_, s.qbar, s.q, s.Jd, pinocchio::ARG1);
      J.middleRows(k * nv_, nv_) = s.Jd;
    }
  }

 private:
  template <class A, class B2, class C>
  void check_shapes(Eigen::Index N, const A& U, const B2& X, const C& F) const {
    check(U.cols() == nu_, "legged steps: controls must be (N, nu)");
    check(X.rows() == N + 1 && X.cols() == nq_ + nv_, "legged steps: X must be (N+1, nq+nv)");
    check(F.rows() == N && F.cols() == 3 * nfeet_, "legged steps: F must be (N, 3 nfeet)");
    check(masks_.size() >= 1, "legged steps: no schedule (set_schedule)");
  }

  // the data copies of threads 1 .. threads_-1 of mode md, those it lacks (each made once)
  void copy_data(ContactMode& md) {
    while ((int)md.copies.size() < threads_ - 1) md.copies.push_back(std::make_unique<DataCopy>(m_, *md.cms));
  }

  // the knot of step k (ScheduledContactEuler._knot: the schedule's last beyond it) and its mode
  Eigen::Index knot(Eigen::Index k) const { return std::min<Eigen::Index>(k, (Eigen::Index)masks_.size() - 1); }
  ContactMode& mode_of(Eigen::Index k) const { return *modes_.at(masks_[knot(k)]); }

  // the contact forces (3 nfeet) of the mode's last stance solve in d
  template <class Row>
  void forces(const ContactMode& md, const Data& d, Row f) const {
    f.setZero();
    for (std::size_t j = 0; j < md.feet.size(); ++j)
      f.segment(3 * md.feet[j], 3) = d.lambda_c.segment(3 * j, 3).transpose();
  }

  // ScheduledContactEuler.step_at from x under s.tau (thread 0's data): x_next and the forces f
  template <class In, class Out, class Row>
  void step(Scratch& s, Eigen::Index k, const In& x, Out x_next, Row f) {
    ContactMode& md = mode_of(k);
    Data& d = md.data(0);
    s.q = x.head(nq_).transpose();
    s.v = x.tail(nv_).transpose();
    if (touchdown_[knot(k)]) s.v = pin_calls::impulse_dynamics(m_, d, s.q, s.v, *md.cms, md.cdatas(0), 0.0, s.st);
    const Vec& a = md.feet.empty()
                       ? pin_calls::aba(m_, d, s.q, s.v, s.tau)
                       : pin_calls::constraint_dynamics(m_, d, s.q, s.v, s.tau, *md.cms, md.cdatas(0), s.st);
    s.vn = s.v + dt_ * a;
    forces(md, d, f);
    s.dq = dt_ * s.vn;
    pin_calls::integrate(m_, s.q, s.dq, s.qn);
    x_next.head(nq_) = s.qn.transpose();
    x_next.tail(nv_) = s.vn.transpose();
  }

  // ScheduledContactEuler.step_jacobians_at and force_jacobians_at from x under s.tau, by thread t (x' in s.xn)
  template <class In, class BX, class BU, class Row, class LX, class LU>
  void linearize(Scratch& s, int t, Eigen::Index k, const In& x, BX Fx, BU Fu, Row f, LX Lx, LU Lu) {
    ContactMode& md = mode_of(k);
    Data& d = md.data(t);
    pin_calls::CDatas& cds = md.cdatas(t);
    s.q = x.head(nq_).transpose();
    s.v = x.tail(nv_).transpose();
    const bool td = touchdown_[knot(k)] != 0;
    if (td) {  // v+ and D = [[I, 0], [dv+/dq, dv+/dv-]] (ContactModes.impulse_derivatives)
      s.v = pin_calls::impulse_dynamics(m_, d, s.q, s.v, *md.cms, cds, 0.0, s.st);
      d.dvc_dq.setZero();  // Pinocchio 4.1 accumulates into it across calls (docs/PITFALLS.md)
      pin_calls::impulse_dynamics_derivatives(m_, d, *md.cms, cds, 0.0, s.st);
      s.dvq = d.ddq_dq;
      s.dvv = I_ + d.ddq_dv;
    }
    const int nc = 3 * (int)md.feet.size();
    stance_derivatives(s, md, d, cds, nc);
    s.vn = s.v + dt_ * s.a;
    s.dq = dt_ * s.vn;
    pin_calls::d_integrate(m_, s.q, s.dq, s.Jq, pinocchio::ARG0);
    pin_calls::d_integrate(m_, s.q, s.dq, s.Jv, pinocchio::ARG1);
    // v' rows [dt da/dq, I + dt da/dv], dt da/dtau B; q' rows dt Jv (v' rows), plus Jq
    s.E.leftCols(nv_) = dt_ * s.daq;
    s.E.rightCols(nv_) = I_ + dt_ * s.dav;
    s.scaled = dt_ * s.dat;
    product(s.scaled, B_, s.Eu);
    s.dtJv = dt_ * s.Jv;
    s.G.bottomRows(nv_) = s.E;
    product(s.dtJv, s.E, s.G.topRows(nv_));
    s.G.topLeftCorner(nv_, nv_) += s.Jq;
    product(s.dtJv, s.Eu, s.Gu.topRows(nv_));
    s.Gu.bottomRows(nv_) = s.Eu;
    auto L = s.Lraw.topRows(nc);  // the mode's force rows [dlambda/dq, dlambda/dv]
    L.leftCols(nv_) = s.dlq.topRows(nc);
    L.rightCols(nv_) = s.dlv.topRows(nc);
    if (td) {  // times D: the first block column gains (.)_v dv+/dq, the second becomes (.)_v dv+/dv-
      s.Gd = s.G;
      product(s.G.rightCols(nv_), s.dvq, s.Gd.leftCols(nv_), true);
      product(s.G.rightCols(nv_), s.dvv, s.Gd.rightCols(nv_));
      Fx = s.Gd;
      auto Lt = s.Ltmp.topRows(nc);
      Lt = L;
      product(Lt.rightCols(nv_), s.dvq, L.leftCols(nv_), true);
      product(Lt.rightCols(nv_), s.dvv, L.rightCols(nv_));
    } else {
      Fx = s.G;
    }
    Fu = s.Gu;
    Lx.setZero();
    Lu.setZero();
    f.setZero();
    product(s.dlt.topRows(nc), B_, s.Lu.topRows(nc));
    for (std::size_t j = 0; j < md.feet.size(); ++j) {
      const int r = 3 * md.feet[j];
      f.segment(r, 3) = s.lam.segment(3 * j, 3).transpose();
      Lx.middleRows(r, 3) = L.middleRows(3 * j, 3);
      Lu.middleRows(r, 3) = s.Lu.middleRows(3 * j, 3);
    }
    pin_calls::integrate(m_, s.q, s.dq, s.qn);
    s.xn.head(nq_) = s.qn;
    s.xn.tail(nv_) = s.vn;
  }

  // ContactModes.derivatives at (s.q, s.v, s.tau) in d: s.a, da/d(q, v, tau), lambda and its derivatives
  // (the top nc rows of s.lam, s.dlq, s.dlv, s.dlt)
  void stance_derivatives(Scratch& s, ContactMode& md, Data& d, pin_calls::CDatas& cds, int nc) {
    if (md.feet.empty()) {
      pin_calls::aba_derivatives(m_, d, s.q, s.v, s.tau);
      s.a = d.ddq;
      s.daq = d.ddq_dq;
      s.dav = d.ddq_dv;
      s.dat = d.Minv;
      s.dat.triangularView<Eigen::StrictlyLower>() = s.dat.transpose().eval();  // the C++ Minv is upper only
      return;
    }
    s.a = pin_calls::constraint_dynamics(m_, d, s.q, s.v, s.tau, *md.cms, cds, s.st);
    s.lam.head(nc) = d.lambda_c;
    pin_calls::constraint_dynamics_derivatives(m_, d, *md.cms, cds, s.st);
    s.daq = d.ddq_dq;
    s.dav = d.ddq_dv;
    s.dat = d.ddq_dtau;
    s.dlq.topRows(nc) = d.dlambda_dq;
    s.dlv.topRows(nc) = d.dlambda_dv;
    s.dlt.topRows(nc) = d.dlambda_dtau;
  }

  const Model& m_;
  Mat B_;
  RowMat Brow_;  // B, row-major: tau = B u by row_major_times
  double dt_;
  int nfeet_, nq_, nv_, n_, nu_;
  pinocchio::ProximalSettings st_;  // the modes' settings, copied into each thread's scratch
  std::map<int, std::unique_ptr<ContactMode>> modes_;
  std::vector<int> masks_, touchdown_;
  int threads_ = 1;
  std::vector<int> taken_;  // the knots each thread took in the last sweep
  std::vector<std::unique_ptr<Scratch>> scratch_;  // scratch_[t]: thread t's
  Mat I_;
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
      .def("set_threads", &LeggedSteps::set_threads, (bp::arg("self"), bp::arg("n")))
      .add_property("threads", &LeggedSteps::threads)
      .add_property("last_shares", &LeggedSteps::last_shares)
      .def("rollout", &LeggedSteps::rollout, (bp::arg("self"), bp::arg("U"), bp::arg("X"), bp::arg("F")))
      .def("feedback_rollout", &LeggedSteps::feedback_rollout,
           (bp::arg("self"), bp::arg("V"), bp::arg("K"), bp::arg("Xbar"), bp::arg("lo"), bp::arg("hi"), bp::arg("X"),
            bp::arg("U"), bp::arg("S"), bp::arg("F")))
      .def("sweep", &LeggedSteps::sweep,
           (bp::arg("self"), bp::arg("U"), bp::arg("X"), bp::arg("Fx"), bp::arg("Fu"), bp::arg("F"), bp::arg("Lx"),
            bp::arg("Lu"), bp::arg("chain")))
      .def("differences", &LeggedSteps::differences, (bp::arg("self"), bp::arg("Xref"), bp::arg("X"), bp::arg("E")))
      .def("difference_jacobians", &LeggedSteps::difference_jacobians,
           (bp::arg("self"), bp::arg("Xbar"), bp::arg("X"), bp::arg("J")));
}
