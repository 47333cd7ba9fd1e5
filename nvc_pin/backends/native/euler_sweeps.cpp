// Compiled hot loops of nvc_pin: semi-implicit Euler rollouts and derivative sweeps over a
// horizon, calling Pinocchio's C++ algorithms directly (no Python call per step).
//
// Arithmetic mirrors nvc_pin/dynamics/euler.py exactly (ABA in the WORLD convention as
// pinocchio::computeABADerivatives uses it; a = ddq * dt; v' = v + a; q' = q (+) v' dt),
// so the states match the pure-Python path. Arrays are C-contiguous numpy arrays:
// X (N+1, nq+nv), tau (N, nv), and per-step matrices stacked as (N*nv, nv).
#include "common.hpp"
#include "pin_calls.hpp"

#include "algorithm_one.hpp"
#include "closed_loop.hpp"
#include "euler_step.hpp"
#include "trajectory_cost.hpp"

#include <algorithm>
#include <cmath>
#include <limits>


// States X[1..N] from X[0] under generalized forces tau (aba only).
void rollout(const Model& m, Data& d, Eigen::Ref<const RowMat> tau, double dt, Eigen::Ref<RowMat> X) {
  const Eigen::Index N = tau.rows(), nq = m.nq, nv = m.nv;
  check(tau.cols() == nv && X.rows() == N + 1 && X.cols() == nq + nv, "rollout: inconsistent shapes");
  Eigen::VectorXd q = X.row(0).head(nq).transpose(), v = X.row(0).segment(nq, nv).transpose();
  Eigen::VectorXd qn(nq), t(nv), a(nv), dq(nv);
  for (Eigen::Index k = 0; k < N; ++k) {
    t = tau.row(k).transpose();
    nvc_native::euler_step(m, d, q, v, t, dt, a, dq, qn, X.row(k + 1));
  }
}

// Steps start..N-1 from X[start]: states and the step Jacobians on the tangent space,
//   F_x = [[Jq + dt Jv dv'/dq, dt Jv dv'/dv], [dv'/dq, dv'/dv]],  dv'/dq = dt da/dq,
//   dv'/dv = I + dt da/dv,  F_u = [[dt Jv dv'/du], [dv'/du]],  dv'/du = dt Minv B,
// with Jq, Jv the Jacobians of q (+) dq (identity for flat models). Fx (N*2nv, 2nv), Fu (N*2nv, nu).
// With step_fn != 0 (a generated step, see rollout_generated) the states come from it, the
// Jacobians from Pinocchio's analytic derivatives at those states.
void sweep(const Model& m, Data& d, Eigen::Ref<const RowMat> tau, const Eigen::Ref<const RowMat>& B, double dt,
           int start, Eigen::Ref<RowMat> X, Eigen::Ref<RowMat> Fx, Eigen::Ref<RowMat> Fu, bool flat,
           std::size_t step_fn) {
  const Eigen::Index N = tau.rows(), nq = m.nq, nv = m.nv, nu = B.cols(), n = 2 * nv;
  check(tau.cols() == nv && X.rows() == N + 1 && X.cols() == nq + nv, "sweep: inconsistent state shapes");
  check(B.rows() == nv && Fx.rows() == N * n && Fx.cols() == n && Fu.rows() == N * n && Fu.cols() == nu,
        "sweep: inconsistent Jacobian shapes");
  check(start >= 0 && start <= N, "sweep: start out of range");
  Eigen::VectorXd q = X.row(start).head(nq).transpose(), v = X.row(start).segment(nq, nv).transpose();
  Eigen::VectorXd qn(nq), t(nv), a(nv), dq(nv);
  Eigen::MatrixXd Mi(nv, nv), Jq(nv, nv), Jv(nv, nv), Fv(nv, n), Fuv(nv, nu);
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(nv, nv);
  nvc_native::GeneratedEulerStep gen(step_fn, nq, nv);
  for (Eigen::Index k = start; k < N; ++k) {
    t = tau.row(k).transpose();
    if (gen) gen(q, v, t, dt, X.row(k + 1).data());
    pin_calls::aba_derivatives(m, d, q, v, t);
    Mi = d.Minv;
    Mi.triangularView<Eigen::StrictlyLower>() = Mi.transpose();
    Fv.leftCols(nv) = d.ddq_dq * dt;
    Fv.rightCols(nv) = d.ddq_dv * dt + I;
    Fuv.noalias() = Mi * B;  // no temporary: the same numbers as (Mi * B) * dt
    Fuv *= dt;
    if (gen) {
      v = X.row(k + 1).segment(nq, nv).transpose();
    } else {
      a = d.ddq * dt;
      v = v + a;
    }
    dq = v * dt;
    auto Fxk = Fx.middleRows(k * n, n);
    auto Fuk = Fu.middleRows(k * n, n);
    Fxk.bottomRows(nv) = Fv;
    Fuk.bottomRows(nv) = Fuv;
    Fxk.topRows(nv) = Fv * dt;
    Fuk.topRows(nv) = Fuv * dt;
    if (flat) {
      Fxk.topLeftCorner(nv, nv) += I;
    } else {
      // Jq and Jv are block diagonal, one block per joint, and the identity for joints on a
      // vector space: multiply only the blocks of the others (free flyer, spherical, ...)
      Jq.setZero();
      Jv.setZero();
      pin_calls::d_integrate(m, q, dq, Jq, pinocchio::ARG0);
      pin_calls::d_integrate(m, q, dq, Jv, pinocchio::ARG1);
      for (std::size_t j = 1; j < m.joints.size(); ++j) {
        const int iv = m.joints[j].idx_v(), nvj = m.joints[j].nv();
        const auto Jvj = Jv.block(iv, iv, nvj, nvj);
        if (Jvj.isIdentity(0.0)) continue;
        Fxk.block(iv, 0, nvj, n).noalias() = (Jvj * Fv.middleRows(iv, nvj)) * dt;
        Fuk.block(iv, 0, nvj, nu).noalias() = (Jvj * Fuv.middleRows(iv, nvj)) * dt;
      }
      Fxk.topLeftCorner(nv, nv) += Jq;
    }
    if (gen) {
      q = X.row(k + 1).head(nq).transpose();
      continue;
    }
    pin_calls::integrate(m, q, dq, qn);
    q = qn;
    X.row(k + 1).head(nq) = q.transpose();
    X.row(k + 1).segment(nq, nv) = v.transpose();
  }
}

// Discrete adjoint: rho[N] = G[N], rho[k] = Fx[k]^T rho[k+1] + G[k]. Fx (N*n, n), G and rho (N+1, n).
void costates(const Eigen::Ref<const RowMat>& Fx, const Eigen::Ref<const RowMat>& G, Eigen::Ref<RowMat> rho) {
  const Eigen::Index n = G.cols(), N = G.rows() - 1;
  check(Fx.rows() == N * n && Fx.cols() == n && rho.rows() == N + 1 && rho.cols() == n, "costates: shapes");
  rho.row(N) = G.row(N);
  for (Eigen::Index k = N - 1; k >= 0; --k)
    rho.row(k).noalias() = G.row(k) + rho.row(k + 1) * Fx.middleRows(k * n, n);
}


// StateCost for Python (QuadraticCost): cost as its tuple; G (N+1, 2nv) written when grad.
double state_cost(const Model& m, Eigen::Ref<const RowMat> X, const bp::tuple& cost, double dt, bool grad,
                  Eigen::Ref<RowMat> G) {
  StateCost c(m, cost);
  return c(m, X, dt, grad, G);
}



// One NVC update from a derivative sweep (Section III, eq. (8) with alpha_d = -gamma J, clip
// saturation), the arithmetic of ControlProblem._adjoint + NVC.direction in the same order:
//   J and G = StateCost(X) (gradient on the tangent space), rho and F_u^T rho by
//   costates_gradient, p_k = (F_u^T rho)_k / dt (h^T rho of the paper),
//   w_k = (-gamma J) / (1 + p_k^T R^-1 p_k) R^-1 p_k   (Sherman-Morrison form of eq. (8)),
//   predicted = -dt sum_k p_k^T (clip(u_k + w_k) - u_k)   (eq. (12), first order).
// cost = (x_goal, Q, P, diag, flat, lin_q, lin_v, so2_q, so2_v), StateCost's tuple
// (Boost.Python takes at most 15 arguments). Writes G (N+1, n), rho (N+1, n), p (N, nu),
// W (N, nu). Returns (J, predicted); J = +inf (and predicted NaN) when X, J or p is not finite.
bp::tuple adjoint_update(const Model& m, Eigen::Ref<const RowMat> X, const Eigen::Ref<const RowMat>& Fx,
                         const Eigen::Ref<const RowMat>& Fu, const bp::tuple& cost, double dt, Eigen::Ref<RowMat> G,
                         Eigen::Ref<RowMat> rho, Eigen::Ref<RowMat> p, const Eigen::Ref<const RowMat>& R_inv,
                         double gamma, const Eigen::Ref<const RowMat>& U, const Eigen::VectorXd& lo,
                         const Eigen::VectorXd& hi, Eigen::Ref<RowMat> W) {
  StateCost c(m, cost);
  const Eigen::Index N = U.rows(), nu = U.cols();
  check(X.rows() == N + 1 && p.rows() == N && p.cols() == nu && W.rows() == N && W.cols() == nu,
        "adjoint_update: X (N+1, nx), p and W (N, nu) with U (N, nu)");
  check(R_inv.rows() == nu && R_inv.cols() == nu && lo.size() == nu && hi.size() == nu,
        "adjoint_update: R_inv (nu, nu), lo and hi (nu,)");
  const double inf = std::numeric_limits<double>::infinity(), nan = std::numeric_limits<double>::quiet_NaN();
  const double J = c(m, X, dt, true, G);
  if (!std::isfinite(J)) return bp::make_tuple(inf, nan);
  costates_gradient(Fx, Fu, G, rho, p);
  p /= dt;
  if (!p.allFinite()) return bp::make_tuple(inf, nan);
  return bp::make_tuple(J, nvc_direction(J, p, R_inv, gamma, U, lo, hi, dt, W));
}


// ---------------------------------------------------------------------------------------------
// The same loops over a generated step (nvc_pin/backends/native/codegen.cpp, compiled per model by
// nvc_pin/backends/generated.py): functions void f(const double* x, double* y) passed by address
// (GeneratedFn, closed_loop.hpp).

// rollout() with the generated nvc_step. x = [q, v, tau, dt] -> y = [q', v'] (written into X[k+1]).
void rollout_generated(std::size_t step_fn, Eigen::Ref<const RowMat> tau, double dt, Eigen::Ref<RowMat> X) {
  const Eigen::Index N = tau.rows(), nv = tau.cols(), nx = X.cols(), nq = nx - nv;
  check(X.rows() == N + 1 && nq >= nv, "rollout_generated: inconsistent shapes");
  nvc_native::GeneratedEulerStep step(generated_address(step_fn), nq, nv);
  for (Eigen::Index k = 0; k < N; ++k)
    step(X.row(k).head(nq).transpose(), X.row(k).tail(nv).transpose(), tau.row(k).transpose(), dt,
         X.row(k + 1).data());
}

// One generated step from x (nq+nv,) under tau (nv,): x' (nq+nv,) (the plant's step).
Eigen::VectorXd step_generated(std::size_t step_fn, const Eigen::VectorXd& x, const Eigen::VectorXd& tau, double dt) {
  const Eigen::Index nx = x.size(), nv = tau.size(), nq = nx - nv;
  check(nx > nv && nq >= nv, "step_generated: x (nq+nv,) and tau (nv,)");
  nvc_native::GeneratedEulerStep step(generated_address(step_fn), nq, nv);
  Eigen::VectorXd out(nx);
  step(x.head(nq), x.tail(nv), tau, dt, out.data());
  return out;
}

// sweep() with the generated nvc_step and nvc_jac: states and F_x, F_u = F_tau B of steps
// start..N-1 from X[start]. Fx (N*2nv, 2nv), Fu (N*2nv, nu).
void sweep_generated(std::size_t step_fn, std::size_t jac_fn, Eigen::Ref<const RowMat> tau,
                     const Eigen::Ref<const RowMat>& B, double dt, int start, Eigen::Ref<RowMat> X,
                     Eigen::Ref<RowMat> Fx, Eigen::Ref<RowMat> Fu) {
  const GeneratedFn jac = generated(jac_fn);
  const Eigen::Index N = tau.rows(), nv = tau.cols(), nx = X.cols(), nq = nx - nv, n = 2 * nv, nu = B.cols();
  check(X.rows() == N + 1 && nq >= nv && B.rows() == nv, "sweep_generated: inconsistent state shapes");
  check(Fx.rows() == N * n && Fx.cols() == n && Fu.rows() == N * n && Fu.cols() == nu,
        "sweep_generated: inconsistent Jacobian shapes");
  check(start >= 0 && start <= N, "sweep_generated: start out of range");
  nvc_native::GeneratedEulerStep step(generated_address(step_fn), nq, nv);
  Eigen::VectorXd in(nx + nv + 1 + nq);  // the Jacobian's input: the step's, then q'
  Eigen::VectorXd y(n * n + n * nv);
  for (Eigen::Index k = start; k < N; ++k) {
    step(X.row(k).head(nq).transpose(), X.row(k).tail(nv).transpose(), tau.row(k).transpose(), dt,
         X.row(k + 1).data());
    in.head(nx + nv + 1) = step.input();
    in.tail(nq) = X.row(k + 1).head(nq).transpose();
    jac(in.data(), y.data());
    Fx.middleRows(k * n, n) = Eigen::Map<const RowMat>(y.data(), n, n);
    Fu.middleRows(k * n, n).noalias() = Eigen::Map<const RowMat>(y.data() + n * n, n, nv) * B;
  }
}

// adjoint_update() without F_x: the costates by the generated vector-Jacobian product nvc_vjp,
//   rho[N] = G[N],  (a, b) = vjp(x_k, tau_k, x_{k+1}; rho[k+1]),  rho[k] = G[k] + a,
//   p_k = B^T b / dt  (= F_u[k]^T rho[k+1] / dt),
// one reverse sweep per step instead of the Jacobians. dyn = (vjp address, tau (N, nv), B (nv, nu));
// the other arguments and the result are those of adjoint_update.
bp::tuple adjoint_update_vjp(const Model& m, Eigen::Ref<const RowMat> X, const bp::tuple& dyn, const bp::tuple& cost,
                             double dt, Eigen::Ref<RowMat> G, Eigen::Ref<RowMat> rho, Eigen::Ref<RowMat> p,
                             const Eigen::Ref<const RowMat>& R_inv, double gamma, const Eigen::Ref<const RowMat>& U,
                             const Eigen::VectorXd& lo, const Eigen::VectorXd& hi, Eigen::Ref<RowMat> W) {
  check(bp::len(dyn) == 3, "adjoint_update_vjp: dyn must be (vjp address, tau, B)");
  const GeneratedFn vjp = generated(bp::extract<std::size_t>(dyn[0]));
  const RowMat tau = bp::extract<RowMat>(dyn[1]), B = bp::extract<RowMat>(dyn[2]);
  StateCost c(m, cost);
  const Eigen::Index N = U.rows(), nu = U.cols(), nq = m.nq, nv = m.nv, nx = nq + nv, n = 2 * nv;
  check(X.rows() == N + 1 && X.cols() == nx && p.rows() == N && p.cols() == nu && W.rows() == N && W.cols() == nu,
        "adjoint_update_vjp: X (N+1, nx), p and W (N, nu) with U (N, nu)");
  check(tau.rows() == N && tau.cols() == nv && B.rows() == nv && B.cols() == nu,
        "adjoint_update_vjp: tau (N, nv) and B (nv, nu)");
  check(rho.rows() == N + 1 && rho.cols() == n && R_inv.rows() == nu && R_inv.cols() == nu && lo.size() == nu &&
            hi.size() == nu,
        "adjoint_update_vjp: rho (N+1, 2nv), R_inv (nu, nu), lo and hi (nu,)");
  const double inf = std::numeric_limits<double>::infinity(), nan = std::numeric_limits<double>::quiet_NaN();
  const double J = c(m, X, dt, true, G);
  if (!std::isfinite(J)) return bp::make_tuple(inf, nan);
  Eigen::VectorXd in(nx + nv + 1 + nq + n), out(n + nv);
  in[nx + nv] = dt;
  rho.row(N) = G.row(N);
  for (Eigen::Index k = N - 1; k >= 0; --k) {
    in.head(nx) = X.row(k).transpose();
    in.segment(nx, nv) = tau.row(k).transpose();
    in.segment(nx + nv + 1, nq) = X.row(k + 1).head(nq).transpose();
    in.tail(n) = rho.row(k + 1).transpose();
    vjp(in.data(), out.data());
    rho.row(k) = G.row(k) + out.head(n).transpose();
    p.row(k).noalias() = out.tail(nv).transpose() * B;
  }
  p /= dt;
  if (!p.allFinite()) return bp::make_tuple(inf, nan);
  return bp::make_tuple(J, nvc_direction(J, p, R_inv, gamma, U, lo, hi, dt, W));
}

// ---------------------------------------------------------------------------------------------
// NVC on the pre-stabilised rollout in one call: the twin of NVC._algorithm_one
// (nvc_pin/control/nvc.py) for its compiled case (eq. (8) with alpha_d = -gamma J, clip
// saturation, Algorithm I's backtracking from beta = 0), flat models on the generated step. The
// pieces are those the Python loop calls on its compiled path: ClosedLoopDynamics (feedback_rollout,
// feedback_costates_vjp), StateCost and nvc_direction; its control and wall terms sum in another order (rounding).


// TrajectoryCost for Python (QuadraticCost's compiled pass): G (N+1, 2nv) and Gu (N, nu) written when grad.
double trajectory_cost(const Model& m, Eigen::Ref<const RowMat> X, Eigen::Ref<const RowMat> U, const bp::tuple& cost,
                       double dt, bool grad, Eigen::Ref<RowMat> G, Eigen::Ref<RowMat> Gu) {
  check(X.rows() == U.rows() + 1, "trajectory_cost: X (N+1, nx) with U (N, nu)");
  check(!grad || (Gu.rows() == U.rows() && Gu.cols() == U.cols()), "trajectory_cost: Gu must be (N, nu)");
  TrajectoryCost c(m, cost, U.cols());
  return c(m, X, U, dt, grad, G, Gu);
}


// ClosedLoopDynamics::rollout for Python (FeedbackRollout's compiled rollout): tangent is
// (lin_q, lin_v, so2_q, so2_v), step 0 takes Pinocchio's step; writes X[1..N], U and S.
void feedback_rollout(const Model& m, Data& d, std::size_t step_fn, const Eigen::Ref<const RowMat>& V,
                      const Eigen::Ref<const RowMat>& K, const Eigen::Ref<const RowMat>& Xbar,
                      const Eigen::Ref<const RowMat>& B, const Eigen::VectorXd& lo, const Eigen::VectorXd& hi,
                      double dt, const bp::tuple& tangent, Eigen::Ref<RowMat> X, Eigen::Ref<RowMat> U,
                      Eigen::Ref<RowMat> S) {
  const FlatTangent t(m.nq, m.nv, tangent);
  ClosedLoopDynamics loop(m, &d, step_fn, 0, t, B, lo, hi, dt, K, Xbar);
  loop.rollout(V, X, U, S);
}

// ClosedLoopDynamics::costates for Python: writes rho (N+1, 2nv) and grad = g (N, nu).
void feedback_costates_vjp(const Model& m, std::size_t vjp_fn, const Eigen::Ref<const RowMat>& X,
                           const Eigen::Ref<const RowMat>& U, const Eigen::Ref<const RowMat>& B,
                           const Eigen::Ref<const RowMat>& S, const Eigen::Ref<const RowMat>& K,
                           const Eigen::Ref<const RowMat>& G, const Eigen::Ref<const RowMat>& Gu, double dt,
                           Eigen::Ref<RowMat> rho, Eigen::Ref<RowMat> grad) {
  const Eigen::Index nu = B.cols();
  const FlatTangent none(m.nq, m.nv);  // the costates take no difference
  const Eigen::VectorXd unbounded = Eigen::VectorXd::Constant(nu, std::numeric_limits<double>::infinity());
  ClosedLoopDynamics loop(m, nullptr, 0, generated_address(vjp_fn), none, B, -unbounded, unbounded, dt, K, X);
  RowMat r(X.rows(), 2 * m.nv);
  loop.costates(X, U, S, G, Gu, grad, &r);
  check(rho.rows() == r.rows() && rho.cols() == r.cols(), "feedback_costates_vjp: rho must be (N+1, 2nv)");
  rho = r;
}



// The pre-stabilised rollout as algorithm_one's Evaluator: the current and the candidate trajectory.
struct FeedbackEvaluator {
  FeedbackEvaluator(FeedbackLoop& loop, Eigen::Index N, Eigen::Index nx, Eigen::Index nu)
      : loop(loop), cur(N, nx, nu), cand(N, nx, nu) {}
  bool sensitivity(const RowMat& plan, bool first, double& J, RowMat& p) {
    if (first) loop.rollout(plan, cur);
    return loop.sensitivity(cur, J, p);
  }
  double candidate(const RowMat& trial, double) {
    loop.rollout(trial, cand);
    return cand.J;
  }
  void keep() { std::swap(cur, cand); }
  double current_J() const { return cur.J; }
  FeedbackLoop& loop;
  ClosedLoop cur, cand;
};

// The whole update: algorithm_one (algorithm_one.hpp) on the closed-loop rollout from x0. The
// settings s are made once per controller (FeedbackNvcSettings); the cost, (state_args, R_u, u_ref,
// wall) as QuadraticCost's native_cost_args gives it (TrajectoryCost), is read on every call. Writes
// the accepted plan Vout (N, nu), its closed-loop states X (N+1, nx) and applied controls U (N, nu)
// (the first rollout's when nothing was accepted); returns a FeedbackNvcResult. Status kNonfinite
// leaves Vout = V and X, U undefined.
FeedbackNvcResult feedback_nvc_update(const Model& m, std::size_t step_fn, std::size_t vjp_fn,
                                      const Eigen::VectorXd& x0, const Eigen::Ref<const RowMat>& V,
                                      const Eigen::Ref<const RowMat>& K, const Eigen::Ref<const RowMat>& Xbar,
                                      const FeedbackNvcSettings& s, const bp::tuple& cost, int beta_prev,
                                      double last_ratio, Eigen::Ref<RowMat> Vout, Eigen::Ref<RowMat> X,
                                      Eigen::Ref<RowMat> U) {
  const Eigen::Index N = V.rows(), nu = V.cols(), nq = m.nq, nv = m.nv, nx = nq + nv;
  TrajectoryCost cost_of(m, cost, nu);
  check(cost_of.state.flat, "feedback_nvc_update: flat models only");
  check(x0.size() == nx && Xbar.rows() == N + 1 && Xbar.cols() == nx && K.rows() == N * nu && K.cols() == 2 * nv,
        "feedback_nvc_update: x0 (nx,), Xbar (N+1, nx), K (N*nu, 2nv) with V (N, nu)");
  check(s.B.rows() == nv && s.B.cols() == nu, "feedback_nvc_update: the settings' B must be (nv, nu) with V (N, nu)");
  check(Vout.rows() == N && Vout.cols() == nu && X.rows() == N + 1 && X.cols() == nx && U.rows() == N &&
            U.cols() == nu,
        "feedback_nvc_update: Vout and U (N, nu), X (N+1, nx)");
  check(beta_prev >= 0, "feedback_nvc_update: beta_prev >= 0");
  check(K.outerStride() == K.cols() && Xbar.outerStride() == Xbar.cols() && V.outerStride() == V.cols(),
        "feedback_nvc_update: K, Xbar and V must be C-contiguous");
  ClosedLoopDynamics dynamics(m, nullptr, generated_address(step_fn), generated_address(vjp_fn),
                              cost_of.state.tangent, s.B, s.lo, s.hi, s.dt, K, Xbar);
  FeedbackLoop loop(m, dynamics, cost_of, s.dt, N, nu);
  FeedbackEvaluator ev(loop, N, nx, nu);
  ev.cur.X.row(0) = x0.transpose();
  ev.cand.X.row(0) = x0.transpose();
  RowMat plan = V;
  const FeedbackNvcResult r = algorithm_one(ev, plan, s, beta_prev, last_ratio, false);
  Vout = (r.status == kNonfinite) ? RowMat(V) : plan;
  if (r.status != kNonfinite) {
    X = ev.cur.X;
    U = ev.cur.U;
  }
  return r;
}

BOOST_PYTHON_MODULE(_nvc_euler_sweeps) {
  eigenpy::enableEigenPy();
  eigenpy::enableEigenPySpecific<RowMat>();
  bp::def("rollout", &rollout, (bp::arg("model"), bp::arg("data"), bp::arg("tau"), bp::arg("dt"), bp::arg("X")));
  bp::def("sweep", &sweep,
          (bp::arg("model"), bp::arg("data"), bp::arg("tau"), bp::arg("B"), bp::arg("dt"), bp::arg("start"),
           bp::arg("X"), bp::arg("Fx"), bp::arg("Fu"), bp::arg("flat"), bp::arg("step") = 0));
  bp::def("costates", &costates, (bp::arg("Fx"), bp::arg("G"), bp::arg("rho")));
  bp::def("state_cost", &state_cost,
          (bp::arg("model"), bp::arg("X"), bp::arg("cost"), bp::arg("dt"), bp::arg("grad"), bp::arg("G")));
  bp::def("trajectory_cost", &trajectory_cost,
          (bp::arg("model"), bp::arg("X"), bp::arg("U"), bp::arg("cost"), bp::arg("dt"), bp::arg("grad"), bp::arg("G"),
           bp::arg("Gu")));
  bp::def("costates_gradient", &costates_gradient,
          (bp::arg("Fx"), bp::arg("Fu"), bp::arg("G"), bp::arg("rho"), bp::arg("grad")));
  bp::def("adjoint_update", &adjoint_update,
          (bp::arg("model"), bp::arg("X"), bp::arg("Fx"), bp::arg("Fu"), bp::arg("cost"), bp::arg("dt"), bp::arg("G"),
           bp::arg("rho"), bp::arg("p"), bp::arg("R_inv"), bp::arg("gamma"), bp::arg("U"), bp::arg("lo"),
           bp::arg("hi"), bp::arg("W")));
  bp::def("rollout_generated", &rollout_generated, (bp::arg("step"), bp::arg("tau"), bp::arg("dt"), bp::arg("X")));
  bp::def("feedback_costates_vjp", &feedback_costates_vjp,
          (bp::arg("model"), bp::arg("vjp"), bp::arg("X"), bp::arg("U"), bp::arg("B"), bp::arg("S"), bp::arg("K"), bp::arg("G"),
           bp::arg("Gu"), bp::arg("dt"), bp::arg("rho"), bp::arg("grad")));
  bp::def("feedback_rollout", &feedback_rollout,
          (bp::arg("model"), bp::arg("data"), bp::arg("step"), bp::arg("V"), bp::arg("K"), bp::arg("Xbar"),
           bp::arg("B"), bp::arg("lo"), bp::arg("hi"), bp::arg("dt"), bp::arg("tangent"), bp::arg("X"), bp::arg("U"),
           bp::arg("S")));
  bp::def("step_generated", &step_generated, (bp::arg("step"), bp::arg("x"), bp::arg("tau"), bp::arg("dt")));
  bp::def("sweep_generated", &sweep_generated,
          (bp::arg("step"), bp::arg("jac"), bp::arg("tau"), bp::arg("B"), bp::arg("dt"), bp::arg("start"), bp::arg("X"),
           bp::arg("Fx"), bp::arg("Fu")));
  bp::class_<FeedbackNvcSettings>("FeedbackNvcSettings", bp::init<bp::dict>(bp::arg("settings")));
  bp::class_<FeedbackNvcResult>("FeedbackNvcResult")
      .def_readonly("status", &FeedbackNvcResult::status)
      .def_readonly("J_default", &FeedbackNvcResult::J_default)
      .def_readonly("J", &FeedbackNvcResult::J)
      .def_readonly("iterations", &FeedbackNvcResult::iterations)
      .def_readonly("accepted", &FeedbackNvcResult::accepted)
      .def_readonly("backtracks", &FeedbackNvcResult::backtracks)
      .def_readonly("evaluations", &FeedbackNvcResult::evaluations)
      .def_readonly("beta_prev", &FeedbackNvcResult::beta_prev)
      .def_readonly("last_ratio", &FeedbackNvcResult::last_ratio)
      .def_readonly("beta0", &FeedbackNvcResult::beta0);
  bp::def("feedback_nvc_update", &feedback_nvc_update,
          (bp::arg("model"), bp::arg("step"), bp::arg("vjp"), bp::arg("x0"), bp::arg("V"), bp::arg("K"), bp::arg("Xbar"),
           bp::arg("settings"), bp::arg("cost"), bp::arg("beta_prev"), bp::arg("last_ratio"), bp::arg("Vout"),
           bp::arg("X"), bp::arg("U")));
  bp::def("adjoint_update_vjp", &adjoint_update_vjp,
          (bp::arg("model"), bp::arg("X"), bp::arg("dyn"), bp::arg("cost"), bp::arg("dt"), bp::arg("G"), bp::arg("rho"),
           bp::arg("p"), bp::arg("R_inv"), bp::arg("gamma"), bp::arg("U"), bp::arg("lo"), bp::arg("hi"), bp::arg("W")));
}

