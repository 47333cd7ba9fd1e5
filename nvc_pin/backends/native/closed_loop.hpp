// The pre-stabilised (closed-loop) rollout of nvc_pin/control/feedback_rollout.py in C++: its
// rollout and costate recursion (ClosedLoopDynamics) and, with a TrajectoryCost, what NVC's update
// evaluates of a plan (FeedbackLoop). The generated step and its vector-Jacobian product are called
// by address (nvc_pin/backends/generated.py).
#pragma once

#include "common.hpp"
#include "euler_step.hpp"
#include "trajectory_cost.hpp"

#include <algorithm>
#include <cmath>

// Generated functions void f(const double* x, double* y), passed by address.
using GeneratedFn = void (*)(const double*, double*);

// The address of a generated function that must be there (ValueError when 0).
inline std::size_t generated_address(std::size_t address) {
  check(address != 0, "generated step: null function address");
  return address;
}
inline GeneratedFn generated(std::size_t address) { return reinterpret_cast<GeneratedFn>(generated_address(address)); }

// One closed-loop trajectory of the pre-stabilised rollout and what the update needs of it.
struct ClosedLoop {
  RowMat X, U, S;
  double J = 0.0;
  ClosedLoop(Eigen::Index N, Eigen::Index nx, Eigen::Index nu) : X(N + 1, nx), U(N, nu), S(N, nu) {}
};

// The pre-stabilised rollout of nvc_pin/control/feedback_rollout.py and its costates, with the gains
// K (N*nu, 2nv) around the nominal Xbar (N+1, nx) fixed (flat models; FlatTangent's x (-) xbar):
//   u_k = clamp(V_k + K_k (x_k (-) xbar_k), lo, hi),  x_{k+1} = F(x_k, B u_k),
// F the generated step (step_fn; or Pinocchio's euler_step when step_fn = 0 and a Data is given),
// and by the generated step's vector-Jacobian product (vjp_fn, no F_x):
//   g_k = S_k (B^T F_tau^T rho_{k+1} + Gu_k) = dJ/dv_k,  rho_k = G_k + F_x^T rho_{k+1} + K_k^T g_k,
//   rho_N = G_N.
// S_k is 1 where u_k was not clamped. It keeps its scratch vectors: nothing is allocated per step.
class ClosedLoopDynamics {
 public:
  ClosedLoopDynamics(const Model& m, Data* d, std::size_t step_fn, std::size_t vjp_fn, const FlatTangent& tangent,
                     const Eigen::Ref<const RowMat>& B, const Eigen::VectorXd& lo, const Eigen::VectorXd& hi,
                     double dt, const Eigen::Ref<const RowMat>& K, const Eigen::Ref<const RowMat>& Xbar)
      : m_(m), d_(d), step_(step_fn, m.nq, m.nv), vjp_(reinterpret_cast<GeneratedFn>(vjp_fn)), t_(tangent), B_(B),
        BT_(B.transpose()), lo_(lo), hi_(hi), dt_(dt), K_(K), Xbar_(Xbar), nq_(m.nq), nv_(m.nv), nu_(B.cols()),
        n_(2 * m.nv), N_(Xbar.rows() - 1), dx_(n_), raw_(nu_), tau_(nv_), g_(nu_), kg_(n_),
        in_(m.nq + 2 * m.nv + 1 + m.nq + 2 * m.nv), out_(3 * m.nv), rho_(n_), q_(m.nq), v_(m.nv), qn_(m.nq), a_(m.nv),
        dq_(m.nv) {
    check(B.rows() == nv_ && lo.size() == nu_ && hi.size() == nu_, "closed loop: B (nv, nu), lo and hi (nu,)");
    check(K.rows() == N_ * nu_ && K.cols() == n_ && Xbar.cols() == nq_ + nv_,
          "closed loop: K (N*nu, 2nv) and Xbar (N+1, nx)");
    check(K.outerStride() == K.cols() && Xbar.outerStride() == Xbar.cols() && B_.size() == nv_ * nu_,
          "closed loop: K and Xbar must be C-contiguous");
  }

  // From X[0]: X[1..N] (N+1, nx), the applied U (N, nu) and S (N, nu) of the plan V (N, nu).
  void rollout(const Eigen::Ref<const RowMat>& V, Eigen::Ref<RowMat> X, Eigen::Ref<RowMat> U, Eigen::Ref<RowMat> S) {
    check(V.rows() == N_ && V.cols() == nu_ && X.rows() == N_ + 1 && X.cols() == nq_ + nv_ && U.rows() == N_ &&
              U.cols() == nu_ && S.rows() == N_ && S.cols() == nu_,
          "closed loop: V, U and S (N, nu), X (N+1, nx)");
    check(step_ || d_ != nullptr, "closed loop: a generated step or Pinocchio's Data");
    if (!step_) {
      q_ = X.row(0).head(nq_).transpose();
      v_ = X.row(0).tail(nv_).transpose();
    }
    for (Eigen::Index k = 0; k < N_; ++k) {
      t_.difference(X.row(k).data(), Xbar_.row(k).data(), dx_.data());
      small_matvec(K_.row(k * nu_).data(), nu_, n_, dx_.data(), raw_.data());
      for (Eigen::Index i = 0; i < nu_; ++i) {
        const double r = V(k, i) + raw_[i];
        const double u = std::min(std::max(r, lo_[i]), hi_[i]);
        U(k, i) = u;
        S(k, i) = u == r ? 1.0 : 0.0;
      }
      small_matvec(B_.data(), nv_, nu_, U.row(k).data(), tau_.data());
      if (step_)
        step_(X.row(k).head(nq_).transpose(), X.row(k).tail(nv_).transpose(), tau_, dt_, X.row(k + 1).data());
      else
        nvc_native::euler_step(m_, *d_, q_, v_, tau_, dt_, a_, dq_, qn_, X.row(k + 1));
    }
  }

  // The costates of the rollout (X, U, S) under the cost's gradients G (N+1, 2nv) and Gu (N, nu):
  // grad (N, nu) = g_k = dJ/dv_k, and rho (N+1, 2nv) when given.
  void costates(const Eigen::Ref<const RowMat>& X, const Eigen::Ref<const RowMat>& U,
                const Eigen::Ref<const RowMat>& S, const Eigen::Ref<const RowMat>& G,
                const Eigen::Ref<const RowMat>& Gu, Eigen::Ref<RowMat> grad, RowMat* rho = nullptr) {
    check(vjp_ != nullptr, "closed loop: costates need the generated vector-Jacobian product");
    check(X.rows() == N_ + 1 && U.rows() == N_ && U.cols() == nu_ && S.rows() == N_ && S.cols() == nu_ &&
              G.rows() == N_ + 1 && G.cols() == n_ && Gu.rows() == N_ && Gu.cols() == nu_ && grad.rows() == N_ &&
              grad.cols() == nu_ && (rho == nullptr || (rho->rows() == N_ + 1 && rho->cols() == n_)),
          "closed loop costates: X, G, rho (N+1, .), U, S, Gu, grad (N, nu)");
    const Eigen::Index nx = nq_ + nv_;
    double* in = in_.data();
    const double* out = out_.data();
    for (Eigen::Index i = 0; i < n_; ++i) rho_[i] = G(N_, i);
    if (rho != nullptr) rho->row(N_) = rho_.transpose();
    in[nx + nv_] = dt_;
    for (Eigen::Index k = N_ - 1; k >= 0; --k) {
      std::copy_n(X.row(k).data(), nx, in);
      small_matvec(B_.data(), nv_, nu_, U.row(k).data(), in + nx);
      std::copy_n(X.row(k + 1).data(), nq_, in + nx + nv_ + 1);
      std::copy_n(rho_.data(), n_, in + nx + nv_ + 1 + nq_);
      vjp_(in, out_.data());
      small_matvec(BT_.data(), nu_, nv_, out + n_, g_.data());
      for (Eigen::Index i = 0; i < nu_; ++i) {
        g_[i] = (g_[i] + Gu(k, i)) * S(k, i);
        grad(k, i) = g_[i];
      }
      small_matvec(K_.row(k * nu_).data(), nu_, n_, g_.data(), kg_.data(), true);  // K_k^T g_k
      for (Eigen::Index i = 0; i < n_; ++i) rho_[i] = G(k, i) + out[i] + kg_[i];
      if (rho != nullptr) rho->row(k) = rho_.transpose();
    }
  }

 private:
  const Model& m_;
  Data* d_;
  nvc_native::GeneratedEulerStep step_;
  GeneratedFn vjp_;
  const FlatTangent& t_;
  RowMat B_, BT_;
  Eigen::VectorXd lo_, hi_;
  double dt_;
  Eigen::Ref<const RowMat> K_, Xbar_;
  Eigen::Index nq_, nv_, nu_, n_, N_;
  Eigen::VectorXd dx_, raw_, tau_, g_, kg_, in_, out_, rho_;  // rho_: rho_{k+1}, then rho_k
  Eigen::VectorXd q_, v_, qn_, a_, dq_;                        // Pinocchio's step (step_fn = 0)
};

// What the update evaluates of a plan: the closed-loop rollout (ClosedLoopDynamics), its cost
// (TrajectoryCost) and, for eq. (8), p = (dJ/dv) / dt by the costates; one set of buffers.
class FeedbackLoop {
 public:
  FeedbackLoop(const Model& m, ClosedLoopDynamics& dynamics, TrajectoryCost& cost, double dt, Eigen::Index N,
               Eigen::Index nu)
      : m_(m), dyn_(dynamics), cost_(cost), dt_(dt), G_(N + 1, 2 * m.nv), Gu_(N, nu) {}

  // The rollout of the plan V from out.X[0], and out.J.
  void rollout(const RowMat& V, ClosedLoop& out) {
    dyn_.rollout(V, out.X, out.U, out.S);
    out.J = cost_(m_, out.X, out.U, dt_, false, G_, Gu_);
  }

  // J and p of the trajectory t; false when J or p is not finite.
  bool sensitivity(const ClosedLoop& t, double& J, RowMat& p) {
    J = cost_(m_, t.X, t.U, dt_, true, G_, Gu_);
    if (!std::isfinite(J)) return false;
    dyn_.costates(t.X, t.U, t.S, G_, Gu_, p);
    p /= dt_;
    return p.allFinite();
  }

 private:
  const Model& m_;
  ClosedLoopDynamics& dyn_;
  TrajectoryCost& cost_;
  double dt_;
  RowMat G_, Gu_;
};
