// Compiled passes of the box-constrained iLQR baseline (nvc_pin/control/baselines/ilqr.py):
//
// * backward: the Riccati recursion with the box-QP feedforward (Tassa, Mansard, Todorov 2014,
//   "Control-limited differential dynamic programming": projected Newton with a free / clamped
//   set, feedback on the free set only). Eigen only. One input uses the scalar formulas of
//   single_input_backward, several inputs those of ILQR.backward_pass, box_gains and box_qp
//   (nvc_pin/control/baselines/riccati.py), in the same order, so the two paths agree to rounding.
// * forward: the rollout under u = clip(u + alpha k + K (x_new (-) x)) with semi-implicit
//   Euler, ABA in the WORLD convention, a = ddq * dt; v' = v + a; q' = q (+) v' dt, exactly the
//   arithmetic of nvc_pin/dynamics/euler.py and euler_sweeps.cpp (states bit for bit equal to
//   SemiImplicitEuler.step under the same controls).
//
// Arrays are C-contiguous numpy arrays, per-step matrices stacked by rows: Fx (N*n, n),
// Fu (N*n, nu), lxx and Vxx ((N+1)*n, n), K (N*nu, n); n = 2 nv the tangent dimension.
// Every buffer is allocated once per call, none per step.
#define BOOST_PYTHON_MAX_ARITY 20  // forward takes 19 arguments (the default limit is 15)
#include "common.hpp"
#include "pin_calls.hpp"

#include "euler_step.hpp"

#include <cmath>
#include <limits>

using Eigen::Index;

// In-place Cholesky of the leading m x m block of L (lower triangle overwritten); false when
// that block is not positive definite (a non-positive or NaN pivot).
static bool cholesky(Mat& L, Index m) {
  for (Index j = 0; j < m; ++j) {
    double d = L(j, j);
    for (Index p = 0; p < j; ++p) d -= L(j, p) * L(j, p);
    if (!(d > 0.0)) return false;
    d = std::sqrt(d);
    L(j, j) = d;
    for (Index i = j + 1; i < m; ++i) {
      double s = L(i, j);
      for (Index p = 0; p < j; ++p) s -= L(i, p) * L(j, p);
      L(i, j) = s / d;
    }
  }
  return true;
}

// Solves (L L^T) X = X in place for the leading m rows of the first c columns of X.
static void chol_solve(const Mat& L, Index m, Mat& X, Index c) {
  for (Index col = 0; col < c; ++col) {
    for (Index i = 0; i < m; ++i) {
      double s = X(i, col);
      for (Index p = 0; p < i; ++p) s -= L(i, p) * X(p, col);
      X(i, col) = s / L(i, i);
    }
    for (Index i = m - 1; i >= 0; --i) {
      double s = X(i, col);
      for (Index p = i + 1; p < m; ++p) s -= L(p, i) * X(p, col);
      X(i, col) = s / L(i, i);
    }
  }
}

// Scratch of the box QP and the free-set solves (nu inputs, n tangent dimension).
struct Work {
  Mat L, rhs;
  Vec x, xn, grad, step, Hx;
  Eigen::Array<bool, Eigen::Dynamic, 1> free;
  Eigen::VectorXi idx;
  Work(Index nu, Index n)
      : L(nu, nu), rhs(nu, n > 1 ? n : 1), x(nu), xn(nu), grad(nu), step(nu), Hx(nu), free(nu), idx(nu) {}
};

// 1/2 x^T H x + g^T x, with H x in the scratch w.Hx (no allocation).
static double qp_value(const Mat& H, const Vec& g, const Vec& x, Work& w) {
  w.Hx.noalias() = H * x;
  return 0.5 * x.dot(w.Hx) + g.dot(x);
}

// Gathers the free set of w.free into w.idx; returns its size.
static Index gather_free(Work& w) {
  Index m = 0;
  for (Index i = 0; i < w.free.size(); ++i)
    if (w.free(i)) w.idx(m++) = static_cast<int>(i);
  return m;
}

// Free set at x: not (at the lower bound with a positive gradient or at the upper bound with a
// negative one).
static void free_set(const Mat& H, const Vec& g, const Vec& lo, const Vec& hi, Work& w) {
  w.grad.noalias() = H * w.x;
  w.grad += g;
  for (Index i = 0; i < w.x.size(); ++i)
    w.free(i) = !((w.x(i) <= lo(i) && w.grad(i) > 0.0) || (w.x(i) >= hi(i) && w.grad(i) < 0.0));
}

// min 1/2 x^T H x + g^T x s.t. lo <= x <= hi by projected Newton from clip(x0), as box_qp in
// riccati.py (30 Newton steps, 20 halvings, the same acceptance and stopping tests); the minimiser
// in w.x, its free set in w.free.
static void box_qp(const Mat& H, const Vec& g, const Vec& lo, const Vec& hi, const Vec& x0, Work& w,
                   int iterations = 30, double tol = 1e-10) {
  const Index nu = g.size();
  w.x = x0.cwiseMax(lo).cwiseMin(hi);
  double f = qp_value(H, g, w.x, w);
  for (int it = 0; it < iterations; ++it) {
    free_set(H, g, lo, hi, w);
    const Index m = gather_free(w);
    if (m == 0) break;
    for (Index a = 0; a < m; ++a) {
      for (Index b = 0; b < m; ++b) w.L(a, b) = H(w.idx(a), w.idx(b));
      w.rhs(a, 0) = w.grad(w.idx(a));
    }
    if (!cholesky(w.L, m)) break;  // cannot happen for H positive definite
    chol_solve(w.L, m, w.rhs, 1);
    w.step.setZero();
    for (Index a = 0; a < m; ++a) w.step(w.idx(a)) = -w.rhs(a, 0);
    double alpha = 1.0, fn = f;
    bool improved = false;
    for (int h = 0; h < 20; ++h) {
      w.xn = (w.x + alpha * w.step).cwiseMax(lo).cwiseMin(hi);
      fn = qp_value(H, g, w.xn, w);
      if (fn <= f + 1e-12 * std::abs(f)) {
        improved = true;
        break;
      }
      alpha *= 0.5;
    }
    if (!improved) break;
    const bool done = f - fn < tol * (1.0 + std::abs(f));
    w.x = w.xn;
    f = fn;
    if (done) break;
  }
  free_set(H, g, lo, hi, w);
  (void)nu;
}

// The Riccati recursion of ILQR.backward_pass. Returns (ok, dV1, dV2): ok = false when
// Q_uu + mu I is not positive definite at some step (the outputs are then partial).
bp::tuple backward(const Eigen::Ref<const RowMat>& Fx, const Eigen::Ref<const RowMat>& Fu,
                   const Eigen::Ref<const RowMat>& lx, const Eigen::Ref<const RowMat>& lxx,
                   const Eigen::Ref<const RowMat>& lu, const Eigen::Ref<const RowMat>& luu,
                   const Eigen::Ref<const RowMat>& lo, const Eigen::Ref<const RowMat>& hi, double mu,
                   bool second_order, Eigen::Ref<RowMat> kff, Eigen::Ref<RowMat> K, Eigen::Ref<RowMat> Vx,
                   Eigen::Ref<RowMat> Vxx, Eigen::Ref<RowMat> Qus) {
  const Index n = lx.cols(), N = lx.rows() - 1, nu = Fu.cols();
  check(N >= 1 && n >= 1 && nu >= 1, "backward: need N >= 1 steps, n >= 1 states, nu >= 1 inputs");
  check(Fx.rows() == N * n && Fx.cols() == n, "backward: Fx must be (N*n, n)");
  check(Fu.rows() == N * n, "backward: Fu must be (N*n, nu)");
  check(lxx.rows() == (N + 1) * n && lxx.cols() == n, "backward: lxx must be ((N+1)*n, n)");
  check(lu.rows() == N && lu.cols() == nu && luu.rows() == nu && luu.cols() == nu,
        "backward: lu must be (N, nu) and luu (nu, nu)");
  check(lo.rows() == N && lo.cols() == nu && hi.rows() == N && hi.cols() == nu, "backward: lo, hi must be (N, nu)");
  check(kff.rows() == N && kff.cols() == nu && K.rows() == N * nu && K.cols() == n,
        "backward: k must be (N, nu) and K (N*nu, n)");
  check(Vx.rows() == N + 1 && Vx.cols() == n && Vxx.rows() == (N + 1) * n && Vxx.cols() == n,
        "backward: Vx must be (N+1, n) and Vxx ((N+1)*n, n)");
  check(Qus.rows() == N && Qus.cols() == nu, "backward: Qu must be (N, nu)");

  Vec vx = lx.row(N).transpose(), Qx(n), Qu(nu), kk(nu), lok(nu), hik(nu), x0(nu), qux1(n), Kk1(n), vb(n);
  Mat vxx(n, n), Qxx(n, n), Qux(nu, n), Quu(nu, nu), Hreg(nu, nu), VA(n, n), Kk(nu, n), KQuu(n, nu), tmp(n, n);
  Mat A(n, n), Bm(n, nu), luu_m = luu;
  if (second_order)
    vxx = lxx.middleRows(N * n, n);
  else
    vxx.setZero();
  if (!second_order) luu_m.setZero();
  Vx.row(N) = vx.transpose();
  Vxx.middleRows(N * n, n) = vxx;
  Work w(nu, n);
  double d1 = 0.0, d2 = 0.0;
  for (Index k = N - 1; k >= 0; --k) {
    A = Fx.middleRows(k * n, n);
    Bm = Fu.middleRows(k * n, n);
    Qx.noalias() = A.transpose() * vx;
    Qx += lx.row(k).transpose();
    Qu.noalias() = Bm.transpose() * vx;
    Qu += lu.row(k).transpose();
    Qus.row(k) = Qu.transpose();
    if (second_order) {
      VA.noalias() = vxx * A;
      Qxx.noalias() = A.transpose() * VA;
      Qxx += lxx.middleRows(k * n, n);
      Qux.noalias() = Bm.transpose() * VA;
      tmp.leftCols(nu).noalias() = vxx * Bm;
      Quu.noalias() = Bm.transpose() * tmp.leftCols(nu);
      Quu += luu_m;
    } else {
      Qxx.setZero();
      Qux.setZero();
      Quu.setZero();
    }
    if (nu == 1) {  // scalar algebra, as ILQR._backward_single_input
      const double quu = Quu(0, 0), qu = Qu(0), h = quu + mu;
      if (!(h > 0.0)) return bp::make_tuple(false, d1, d2);
      const double du_free = -qu / h, l = lo(k, 0), u = hi(k, 0);
      qux1 = Qux.row(0).transpose();
      double du;
      if (l < du_free && du_free < u) {
        du = du_free;
        Kk1 = qux1 * (-1.0 / h);
        vx = Qx + Kk1 * (quu * du + qu) + qux1 * du;
        vb = quu * Kk1 + qux1;
        vxx = Qxx;
        vxx.noalias() += Kk1 * vb.transpose();
        vxx.noalias() += qux1 * Kk1.transpose();
        K.row(k) = Kk1.transpose();
      } else {
        du = du_free <= l ? l : u;
        vx = Qx + qux1 * du;
        vxx = Qxx;
        K.row(k).setZero();
      }
      kff(k, 0) = du;
      d1 += du * qu;
      d2 += 0.5 * quu * du * du;
    } else {  // box QP, as ILQR.backward_pass and box_qp
      Hreg = Quu;
      Hreg.diagonal().array() += mu;
      w.L = Hreg;
      if (!cholesky(w.L, nu)) return bp::make_tuple(false, d1, d2);
      lok = lo.row(k).transpose();
      hik = hi.row(k).transpose();
      if (k + 1 < N)
        x0 = kff.row(k + 1).transpose();
      else
        x0.setZero();
      box_qp(Hreg, Qu, lok, hik, x0, w);
      kk = w.x;
      Kk.setZero();
      const Index m = gather_free(w);
      if (m > 0) {
        for (Index a = 0; a < m; ++a) {
          for (Index b = 0; b < m; ++b) w.L(a, b) = Hreg(w.idx(a), w.idx(b));
          w.rhs.row(a) = Qux.row(w.idx(a));
        }
        cholesky(w.L, m);  // a principal block of a positive definite matrix
        chol_solve(w.L, m, w.rhs, n);
        for (Index a = 0; a < m; ++a) Kk.row(w.idx(a)) = -w.rhs.row(a);
      }
      kff.row(k) = kk.transpose();
      K.middleRows(k * nu, nu) = Kk;
      d1 += kk.dot(Qu);
      w.Hx.noalias() = Quu * kk;
      d2 += 0.5 * kk.dot(w.Hx);
      KQuu.noalias() = Kk.transpose() * Quu;
      vx = Qx;
      vx.noalias() += KQuu * kk;
      vx.noalias() += Kk.transpose() * Qu;
      vx.noalias() += Qux.transpose() * kk;
      vxx = Qxx;
      vxx.noalias() += KQuu * Kk;
      vxx.noalias() += Kk.transpose() * Qux;
      vxx.noalias() += Qux.transpose() * Kk;
      tmp = 0.5 * (vxx + vxx.transpose());
      vxx = tmp;
    }
    Vx.row(k) = vx.transpose();
    Vxx.middleRows(k * n, n) = vxx;
  }
  return bp::make_tuple(true, d1, d2);
}

// sum_j a[j] b[j] as a chain of fused multiply-adds, s = a0 b0, s = fma(a_j, b_j, s): what
// numpy's (OpenBLAS's) dot of a short row computes, so the feedback term, hence the forward
// pass, can equal the Python path bit for bit (checked on the cart-pole, nu = 1, nv = 2).
static double fma_dot(const double* a, const double* b, Index m) {
  if (m == 0) return 0.0;
  double s = a[0] * b[0];
  for (Index j = 1; j < m; ++j) s = std::fma(a[j], b[j], s);
  return s;
}

// The forward pass of ILQR.forward_pass under semi-implicit Euler: from Xn[0] = x0,
//   u_k = clip(U_k + alpha k_k + K_k (Xn_k (-) X_k), lo, hi),  Xn_{k+1} = F(Xn_k, u_k),
// with (-) = (pin.difference(X_q, Xn_q), Xn_v - X_v). Writes Un (N, nu) and Xn (N+1, nq+nv).
// Early rejection: with Q, R_u positive semi-definite every running cost term
//   dt l_k = dt 1/2 (e_k^T Q e_k + u_k^T R_u u_k),  e_k = (pin.difference(q_goal, q_k), v_k - v_goal),
// is >= 0, so once their partial sum exceeds J_reject (1 + 1e-9) the candidate's cost exceeds
// J_reject too (the margin covers rounding): the pass stops there (J_reject = inf never stops).
// Returns 0 (complete, finite), 1 (a non-finite state) or 2 (stopped early); after a stop or a
// non-finite state the rows not computed are NaN.
int forward(const Model& m, Data& d, const Eigen::Ref<const RowMat>& B, double dt,
            const Eigen::Ref<const Vec>& x0, const Eigen::Ref<const RowMat>& U,
            const Eigen::Ref<const RowMat>& X, const Eigen::Ref<const RowMat>& kff,
            const Eigen::Ref<const RowMat>& K, double alpha, const Eigen::Ref<const Vec>& lo,
            const Eigen::Ref<const Vec>& hi, Eigen::Ref<RowMat> Un, Eigen::Ref<RowMat> Xn,
            const Eigen::Ref<const Vec>& x_goal, const Eigen::Ref<const RowMat>& Q,
            const Eigen::Ref<const RowMat>& Ru, double J_reject, std::size_t step_fn) {
  const Index nq = m.nq, nv = m.nv, nu = U.cols(), N = U.rows(), n = 2 * nv;
  check(B.rows() == nv && B.cols() == nu, "forward: B must be (nv, nu)");
  check(x0.size() == nq + nv && x_goal.size() == nq + nv, "forward: x0 and x_goal must have nq + nv entries");
  check(X.rows() == N + 1 && X.cols() == nq + nv && Xn.rows() == N + 1 && Xn.cols() == nq + nv,
        "forward: X and Xn must be (N+1, nq+nv)");
  check(kff.rows() == N && kff.cols() == nu && K.rows() == N * nu && K.cols() == n,
        "forward: k must be (N, nu) and K (N*nu, 2nv)");
  check(lo.size() == nu && hi.size() == nu, "forward: lo, hi must have nu entries");
  check(Un.rows() == N && Un.cols() == nu, "forward: Un must be (N, nu)");
  check(Q.rows() == n && Q.cols() == n && Ru.rows() == nu && Ru.cols() == nu,
        "forward: Q must be (2nv, 2nv) and R_u (nu, nu)");
  Vec q(nq), v(nv), qn(nq), qref(nq), dq(nv), dv(nv), a(nv), tau(nv), u(nu), step(nv), e(n), Qe(n), Ru_u(nu);
  nvc_native::GeneratedEulerStep gen(step_fn, nq, nv);  // the generated step (nvc_pin/backends/generated.py), if any
  const Vec lov = lo, hiv = hi, qg = x_goal.head(nq), vg = x_goal.tail(nv);
  const bool early = std::isfinite(J_reject), with_ru = Ru.cwiseAbs().maxCoeff() > 0.0;
  const double limit = J_reject + 1e-9 * std::abs(J_reject);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  double running = 0.0;  // sum of dt l_j, j <= k
  Xn.row(0) = x0.transpose();
  q = Xn.row(0).head(nq).transpose();
  v = Xn.row(0).segment(nq, nv).transpose();
  for (Index k = 0; k < N; ++k) {
    qref = X.row(k).head(nq).transpose();
    pin_calls::difference(m, qref, q, dq);
    dv = v - X.row(k).segment(nq, nv).transpose();
    const auto Kk = K.middleRows(k * nu, nu);
    for (Index i = 0; i < nu; ++i) {
      double ui = U(k, i) + alpha * kff(k, i);  // (ff[k] + Kq dq) + Kv dv, the Python order
      ui += fma_dot(Kk.row(i).data(), dq.data(), nv);
      ui += fma_dot(Kk.row(i).data() + nv, dv.data(), nv);
      u(i) = std::min(std::max(ui, lov(i)), hiv(i));
    }
    Un.row(k) = u.transpose();
    if (early) {
      pin_calls::difference(m, qg, q, dq);
      e.head(nv) = dq;
      e.tail(nv) = v - vg;
      Qe.noalias() = Q * e;
      double l = e.dot(Qe);
      if (with_ru) {
        Ru_u.noalias() = Ru * u;
        l += u.dot(Ru_u);
      }
      running += 0.5 * dt * l;
      if (running > limit) {
        Xn.bottomRows(N - k).setConstant(nan);
        Un.bottomRows(N - 1 - k).setConstant(nan);
        return 2;
      }
    }
    tau.noalias() = B * u;
    if (gen) {
      gen(q, v, tau, dt, Xn.row(k + 1).data());
      q = Xn.row(k + 1).head(nq).transpose();
      v = Xn.row(k + 1).segment(nq, nv).transpose();
    } else {
      nvc_native::euler_step(m, d, q, v, tau, dt, a, step, qn, Xn.row(k + 1));
    }
    if (!(q.allFinite() && v.allFinite())) {
      Xn.bottomRows(N - k).setConstant(nan);
      Un.bottomRows(N - 1 - k).setConstant(nan);
      return 1;
    }
  }
  return 0;
}

BOOST_PYTHON_MODULE(_nvc_ilqr_passes) {
  eigenpy::enableEigenPy();
  eigenpy::enableEigenPySpecific<RowMat>();
  bp::def("backward", &backward,
          (bp::arg("Fx"), bp::arg("Fu"), bp::arg("lx"), bp::arg("lxx"), bp::arg("lu"), bp::arg("luu"), bp::arg("lo"),
           bp::arg("hi"), bp::arg("mu"), bp::arg("second_order"), bp::arg("k"), bp::arg("K"), bp::arg("Vx"),
           bp::arg("Vxx"), bp::arg("Qu")));
  bp::def("forward", &forward,
          (bp::arg("model"), bp::arg("data"), bp::arg("B"), bp::arg("dt"), bp::arg("x0"), bp::arg("U"), bp::arg("X"),
           bp::arg("k"), bp::arg("K"), bp::arg("alpha"), bp::arg("lo"), bp::arg("hi"), bp::arg("Un"), bp::arg("Xn"),
           bp::arg("x_goal"), bp::arg("Q"), bp::arg("R_u"), bp::arg("J_reject"), bp::arg("step") = 0));
}
