// The costs of a trajectory that the compiled loops charge: the quadratic state cost of (2) on
// the tangent space (StateCost), the control term measured from a reference (ControlCost), the
// soft wall at position limits (LimitWallCost), a frame's pose against targets on SE(3) (FrameCost)
// and all of them as QuadraticCost and FramePoseCost compute them (TrajectoryCost), with the flat
// tangent difference they share (FlatTangent). The Python twins are nvc_pin/ocp/cost.py,
// nvc_pin/ocp/limit_wall.py and nvc_pin/ocp/frame_cost.py.
#pragma once

#include "common.hpp"
#include "pin_calls.hpp"
#include <pinocchio/spatial.hpp>

#include <algorithm>
#include <cmath>
#include <limits>

// y = A x for the small dense matrices of these loops (A row-major r x c, no temporaries); with
// transpose, y = A^T x. Eigen's general kernels cost more than the arithmetic at these sizes.
inline void small_matvec(const double* A, Eigen::Index r, Eigen::Index c, const double* x, double* y,
                         bool transpose = false) {
  if (!transpose) {
    for (Eigen::Index i = 0; i < r; ++i) {
      double acc = 0.0;
      for (Eigen::Index j = 0; j < c; ++j) acc += A[i * c + j] * x[j];
      y[i] = acc;
    }
  } else {
    for (Eigen::Index j = 0; j < c; ++j) y[j] = 0.0;
    for (Eigen::Index i = 0; i < r; ++i)
      for (Eigen::Index j = 0; j < c; ++j) y[j] += A[i * c + j] * x[i];
  }
}

// The tangent difference x (-) xb of a flat model (only revolute, prismatic and continuous
// joints), the formulas of the Python flat path (nvc_pin/model/manifold.py), so both agree to
// rounding: the velocities and the q entries listed in lin_q (tangent index lin_v) subtract; the
// SO(2) pairs (cos, sin) at so2_q give atan2(cb s - sb c, cb c + sb s) at so2_v.
struct FlatTangent {
  Eigen::Index nq = 0, nv = 0;
  Eigen::VectorXi lin_q, lin_v, so2_q, so2_v;

  FlatTangent() = default;
  FlatTangent(Eigen::Index nq_, Eigen::Index nv_) : nq(nq_), nv(nv_) {}
  // From (lin_q, lin_v, so2_q, so2_v), StateManifold.index_lists.
  FlatTangent(Eigen::Index nq_, Eigen::Index nv_, const bp::object& lists) : nq(nq_), nv(nv_) {
    check(bp::len(lists) == 4, "the tangent's index lists must be (lin_q, lin_v, so2_q, so2_v)");
    lin_q = bp::extract<Eigen::VectorXi>(lists[0]);
    lin_v = bp::extract<Eigen::VectorXi>(lists[1]);
    so2_q = bp::extract<Eigen::VectorXi>(lists[2]);
    so2_v = bp::extract<Eigen::VectorXi>(lists[3]);
    check(lin_q.size() == lin_v.size() && so2_q.size() == so2_v.size(), "the tangent's index lists: lengths");
  }

  // The configuration part of x (-) xb into out[0..nv).
  void difference_q(const double* x, const double* xb, double* out) const {
    for (Eigen::Index i = 0; i < lin_q.size(); ++i) out[lin_v[i]] = x[lin_q[i]] - xb[lin_q[i]];
    for (Eigen::Index i = 0; i < so2_q.size(); ++i) {
      const int j = so2_q[i];
      const double c = x[j], s = x[j + 1], cb = xb[j], sb = xb[j + 1];
      out[so2_v[i]] = std::atan2(cb * s - sb * c, cb * c + sb * s);
    }
  }

  // out (2nv) = x (-) xb.
  void difference(const double* x, const double* xb, double* out) const {
    for (Eigen::Index i = 0; i < nv; ++i) out[nv + i] = x[nq + i] - xb[nq + i];
    difference_q(x, xb, out);
  }
};

// The quadratic state cost of (2) sampled on the grid and its tangent gradient:
//   e_k = X[k] (-) xg,  J = dt sum_{k<N} 1/2 e_k^T Q e_k + 1/2 e_N^T P e_N,
//   G[k] = dt D_k^T Q e_k (k < N), G[N] = D_N^T P e_N,  D_k = d(e_k)/d(x_k) on the tangent space.
// Flat models: FlatTangent's formulas, D = I. Other models: pinocchio::difference and dDifference
// (ARG1). Q, P (n, n); with diag the off-diagonal entries are ignored. Made from the tuple
// (x_goal, Q, P, diag, flat, lin_q, lin_v, so2_q, so2_v) (QuadraticCost.native_state_cost_args);
// it keeps its scratch vectors, so a call allocates nothing per state.
class StateCost {
 public:
  Eigen::VectorXd xg;
  RowMat Q, P;
  bool diag = false, flat = false;
  FlatTangent tangent;

  StateCost(const Model& m, const bp::object& cost) {
    check(bp::len(cost) == 9, "cost must be (x_goal, Q, P, diag, flat, lin_q, lin_v, so2_q, so2_v)");
    xg = bp::extract<Eigen::VectorXd>(cost[0]);
    Q = bp::extract<RowMat>(cost[1]);
    P = bp::extract<RowMat>(cost[2]);
    diag = bp::extract<bool>(cost[3]);
    flat = bp::extract<bool>(cost[4]);
    tangent = FlatTangent(m.nq, m.nv, bp::make_tuple(cost[5], cost[6], cost[7], cost[8]));
    const Eigen::Index n = 2 * m.nv;
    check(xg.size() == m.nq + m.nv, "state cost: x_goal must be (nq+nv,)");
    check(Q.rows() == n && Q.cols() == n && P.rows() == n && P.cols() == n, "state cost: Q and P must be (2nv, 2nv)");
    e_.resize(n);
    we_.resize(n);
    qg_ = xg.head(m.nq);
    qk_.resize(m.nq);
    dq_.resize(m.nv);
    D_.resize(m.nv, m.nv);
  }

  // 1/2 e^T W e of one state x (nq+nv contiguous doubles), W = Q, or P when terminal; e_ and we_
  // hold e and W e after it (the gradient's pieces).
  double term(const Model& m, const double* x, bool terminal) {
    const Eigen::Index nq = m.nq, nv = m.nv;
    if (flat) {
      tangent.difference(x, xg.data(), e_.data());
    } else {
      e_.tail(nv) = Eigen::Map<const Eigen::VectorXd>(x + nq, nv) - xg.tail(nv);
      qk_ = Eigen::Map<const Eigen::VectorXd>(x, nq);
      pin_calls::difference(m, qg_, qk_, dq_);
      e_.head(nv) = dq_;
    }
    const auto& W = terminal ? P : Q;
    if (diag)
      we_ = W.diagonal().cwiseProduct(e_);
    else
      we_.noalias() = W * e_;
    return 0.5 * e_.dot(we_);
  }

  // Whether every term() is >= 0 in floating point: diagonal weights, none negative (then a partial
  // sum of the running terms bounds J from below, exactly).
  bool nonnegative() const {
    return diag && Q.diagonal().minCoeff() >= 0.0 && P.diagonal().minCoeff() >= 0.0;
  }

  // J of the states X (N+1, nq+nv) (+inf when X or J is not finite); G (N+1, 2nv) written when grad.
  double operator()(const Model& m, const Eigen::Ref<const RowMat>& X, double dt, bool grad, Eigen::Ref<RowMat> G) {
    const Eigen::Index nq = m.nq, nv = m.nv, n = 2 * nv, N = X.rows() - 1;
    check(X.cols() == nq + nv && N >= 0, "state cost: X must be (N+1, nq+nv)");
    check(!grad || (G.rows() == N + 1 && G.cols() == n), "state cost: G must be (N+1, 2nv)");
    check(X.innerStride() == 1, "state cost: X must be C-contiguous");
    double run = 0.0, J = 0.0;
    for (Eigen::Index k = 0; k <= N; ++k) {
      const double quad = term(m, X.row(k).data(), k == N);
      if (k < N)
        run += quad;
      else
        J = dt * run + quad;
      if (grad) {
        if (k < N) we_ *= dt;
        if (flat) {
          G.row(k) = we_.transpose();
        } else {
          D_.setZero();  // qk_ holds this state's configuration (set by term)
          pin_calls::d_difference(m, qg_, qk_, D_, pinocchio::ARG1);
          G.row(k).head(nv).noalias() = (D_.transpose() * we_.head(nv)).transpose();
          G.row(k).tail(nv) = we_.tail(nv).transpose();
        }
      }
    }
    return std::isfinite(J) ? J : std::numeric_limits<double>::infinity();
  }

 private:
  Eigen::VectorXd e_, we_, qg_, qk_, dq_;
  Eigen::MatrixXd D_;
};

// The control term of the cost, 1/2 (u - u_ref)^T R_u (u - u_ref) per step, from (R_u (nu, nu),
// u_ref (nu,)); an all-zero R_u: no control term.
struct ControlCost {
  RowMat Ru;
  Eigen::VectorXd u_ref;
  bool active = false;
  ControlCost(const bp::object& Ru_obj, const bp::object& u_ref_obj, Eigen::Index nu) : du_(nu), g_(nu) {
    Ru = bp::extract<RowMat>(Ru_obj);
    u_ref = bp::extract<Eigen::VectorXd>(u_ref_obj);
    check(Ru.rows() == nu && Ru.cols() == nu && u_ref.size() == nu, "the cost's R_u must be (nu, nu) and u_ref (nu,)");
    active = (Ru.array() != 0.0).any();
  }
  // dt sum_k 1/2 (u_k - u_ref)^T R_u (u_k - u_ref); with grad Gu[k] = dt R_u (u_k - u_ref) (0 inactive).
  double operator()(const Eigen::Ref<const RowMat>& U, double dt, bool grad, Eigen::Ref<RowMat> Gu) {
    if (!active) {
      if (grad) Gu.setZero();
      return 0.0;
    }
    const Eigen::Index nu = Ru.rows();
    double uRu = 0.0;
    for (Eigen::Index k = 0; k < U.rows(); ++k) {
      for (Eigen::Index i = 0; i < nu; ++i) du_[i] = U(k, i) - u_ref[i];
      small_matvec(Ru.data(), nu, nu, du_.data(), g_.data());  // R_u symmetric
      for (Eigen::Index i = 0; i < nu; ++i) {
        uRu += du_[i] * g_[i];
        if (grad) Gu(k, i) = dt * g_[i];
      }
    }
    return 0.5 * dt * uRu;
  }

 private:
  Eigen::VectorXd du_, g_;
};

// The soft wall at the position limits, dt sum_{k=0..N} sum_j 1/2 w_j d_kj^2 with
// d_kj = q_kj - clamp(q_kj, lo_j, hi_j) (every state, the last one included), from
// (idx_q, idx_v (int32), lo, hi, w) of the bounded joints (LimitWall.native_args); empty: none.
// With grad, G[k, idx_v_j] += dt w_j d_kj.
struct LimitWallCost {
  Eigen::VectorXi iq, iv;
  Eigen::VectorXd lo, hi, w;
  LimitWallCost(const bp::object& wall, Eigen::Index nq, Eigen::Index nv) {
    check(bp::len(wall) == 5, "the cost's limit wall must be (idx_q, idx_v, lo, hi, w)");
    iq = bp::extract<Eigen::VectorXi>(wall[0]);
    iv = bp::extract<Eigen::VectorXi>(wall[1]);
    lo = bp::extract<Eigen::VectorXd>(wall[2]);
    hi = bp::extract<Eigen::VectorXd>(wall[3]);
    w = bp::extract<Eigen::VectorXd>(wall[4]);
    const Eigen::Index nb = iq.size();
    check(iv.size() == nb && lo.size() == nb && hi.size() == nb && w.size() == nb,
          "the limit wall: idx_q, idx_v, lo, hi and w of one length");
    for (Eigen::Index j = 0; j < nb; ++j)
      check(iq[j] >= 0 && iq[j] < nq && iv[j] >= 0 && iv[j] < nv, "the limit wall: an index outside the model");
  }
  double operator()(const Eigen::Ref<const RowMat>& X, double dt, bool grad, Eigen::Ref<RowMat> G) const {
    double c = 0.0;
    for (Eigen::Index k = 0; k < X.rows(); ++k)
      for (Eigen::Index j = 0; j < iq.size(); ++j) {
        const double q = X(k, iq[j]);
        const double d = q - std::min(std::max(q, lo[j]), hi[j]);
        if (d == 0.0) continue;
        c += 0.5 * w[j] * d * d;
        if (grad) G(k, iv[j]) += dt * w[j] * d;
      }
    return dt * c;
  }
};

// A frame's pose against a target per state, on SE(3): e_k = log6(T_k^-1 M_k) (6,), M_k the frame's
// placement at q_k, T_k the target (linear part first, in the frame's own axes, [m, rad]);
//   J = dt sum_{k<N} 1/2 e_k^T diag(w) e_k + 1/2 e_N^T diag(w_N) e_N,
//   G[k, :nv] += dt J_k^T Jlog6(T_k^-1 M_k)^T diag(w) e_k  (w_N at k = N),
// J_k the frame's LOCAL Jacobian (flat models: the tangent is the velocity space). From
// (frame_id, targets (N+1, 12): rotation row-major then translation, w (6,), w_N (6,))
// (FramePoseCost.native_args); an empty tuple: no frame term. It owns its Pinocchio Data.
class FrameCost {
 public:
  bool active = false;
  FrameCost(const Model& m, const bp::object& args) : data_(m), J_(6, m.nv), Jl_(6, m.nv) {
    J_.setZero();
    if (bp::len(args) == 0) return;
    check(bp::len(args) == 4, "the frame term must be (frame_id, targets, w, w_N)");
    const long f = bp::extract<long>(args[0]);
    check(f >= 0 && f < static_cast<long>(m.nframes), "the frame term: a frame index outside the model");
    frame_ = static_cast<pinocchio::FrameIndex>(f);
    targets_ = bp::extract<RowMat>(args[1]);
    w_ = bp::extract<Eigen::VectorXd>(args[2]);
    wN_ = bp::extract<Eigen::VectorXd>(args[3]);
    check(targets_.cols() == 12, "the frame term: targets must be (N+1, 12)");
    check(w_.size() == 6 && wN_.size() == 6, "the frame term: w and w_N must be (6,)");
    active = true;
  }
  // Adds the frame term of the states X (N+1, nq+nv) to G when grad; returns its part of J.
  double operator()(const Model& m, const Eigen::Ref<const RowMat>& X, double dt, bool grad, Eigen::Ref<RowMat> G) {
    if (!active) return 0.0;
    const Eigen::Index N = X.rows() - 1;
    check(targets_.rows() == X.rows(), "the frame term: one target per state (N+1, 12)");
    double run = 0.0, J = 0.0;
    for (Eigen::Index k = 0; k <= N; ++k) {
      q_ = X.row(k).head(m.nq).transpose();
      if (grad)
        pin_calls::joint_jacobians(m, data_, q_);
      else
        pin_calls::forward_kinematics(m, data_, q_);
      const pinocchio::SE3& M = pin_calls::update_frame_placement(m, data_, frame_);
      Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> R(targets_.row(k).data());
      Eigen::Map<const Eigen::Vector3d> p(targets_.row(k).data() + 9);
      const pinocchio::SE3 E = pinocchio::SE3(Eigen::Matrix3d(R), Eigen::Vector3d(p)).actInv(M);
      e_ = pinocchio::log6(E).toVector();
      const Eigen::VectorXd& w = k < N ? w_ : wN_;
      we_ = w.cwiseProduct(e_);
      const double quad = 0.5 * e_.dot(we_);
      if (k < N)
        run += quad;
      else
        J = dt * run + quad;
      if (grad) {
        if (k < N) we_ *= dt;
        pin_calls::frame_jacobian(m, data_, frame_, pinocchio::LOCAL, J_);
        pinocchio::Jlog6(E, Jlog_);
        Jl_.noalias() = Jlog_ * J_;
        G.row(k).head(m.nv).noalias() += (Jl_.transpose() * we_).transpose();
      }
    }
    return std::isfinite(J) ? J : std::numeric_limits<double>::infinity();
  }

 private:
  Data data_;
  pinocchio::FrameIndex frame_ = 0;
  RowMat targets_;
  Eigen::VectorXd w_, wN_, q_;
  Eigen::Matrix<double, 6, 1> e_, we_;
  Eigen::Matrix<double, 6, 6> Jlog_;
  Data::Matrix6x J_, Jl_;
};

// J of a trajectory with all of QuadraticCost's terms: the state cost (2), the control term and the
// limit wall, from the cost's tuple (state_args, R_u, u_ref, wall) (QuadraticCost.native_cost_args),
// and a frame's pose when the tuple has a fifth entry (FramePoseCost.native_cost_args), read on
// every call (a moved goal, reference or target is seen).
class TrajectoryCost {
 public:
  TrajectoryCost(const Model& m, const bp::tuple& cost, Eigen::Index nu)
      : state(m, checked(cost)[0]), control(cost[1], cost[2], nu), wall(cost[3], m.nq, m.nv),
        frame(m, bp::len(cost) == 5 ? bp::object(cost[4]) : bp::object(bp::tuple())) {}
  // J of the states X (N+1, nx) under the applied controls U (N, nu) (+inf when not finite);
  // with grad also G (N+1, 2nv) = dJ/dx_k and Gu (N, nu) = dJ/du_k beyond the dynamics.
  double operator()(const Model& m, const Eigen::Ref<const RowMat>& X, const Eigen::Ref<const RowMat>& U, double dt,
                    bool grad, Eigen::Ref<RowMat> G, Eigen::Ref<RowMat> Gu) {
    double J = state(m, X, dt, grad, G);
    if (!std::isfinite(J)) return J;
    J += control(U, dt, grad, Gu);
    J += wall(X, dt, grad, G);
    J += frame(m, X, dt, grad, G);
    return std::isfinite(J) ? J : std::numeric_limits<double>::infinity();
  }
  StateCost state;

 private:
  static const bp::tuple& checked(const bp::tuple& cost) {
    check(bp::len(cost) == 4 || bp::len(cost) == 5, "cost must be (state_args, R_u, u_ref, wall[, frame])");
    return cost;
  }
  ControlCost control;
  LimitWallCost wall;
  FrameCost frame;
};
