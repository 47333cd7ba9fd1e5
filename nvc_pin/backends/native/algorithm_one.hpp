// Algorithm I of NVC over any rollout, in C++: the twin of NVC._algorithm_one (nvc_pin/control/nvc.py)
// for its compiled cases (eq. (8) with alpha_d = -gamma J, clip saturation, backtracking from
// beta = 0 or the step memory's start), and the pieces it is made of: eq. (8) in Sherman-Morrison
// form (nvc_direction), the discrete adjoint with the control gradient (costates_gradient), the
// settings bound once per controller (FeedbackNvcSettings) and what an update did (FeedbackNvcResult).
// The rollouts plug in as an Evaluator (see algorithm_one): the pre-stabilised one (euler_sweeps.cpp)
// and the hybrid model's open one (hybrid_sweeps.cpp). The Python bindings of the settings and the
// result are made once, by _nvc_euler_sweeps; the other modules take and return the same C++ types.
#pragma once

#include "common.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

// Costates and the control gradient in one pass: rho as in costates(), and
// grad[k] = Fu[k]^T rho[k+1] (N, nu), with Fu (N*n, nu).
void costates_gradient(const Eigen::Ref<const RowMat>& Fx, const Eigen::Ref<const RowMat>& Fu,
                       const Eigen::Ref<const RowMat>& G, Eigen::Ref<RowMat> rho, Eigen::Ref<RowMat> grad) {
  const Eigen::Index n = G.cols(), N = G.rows() - 1, nu = Fu.cols();
  check(Fx.rows() == N * n && Fx.cols() == n && Fu.rows() == N * n && rho.rows() == N + 1 && rho.cols() == n &&
            grad.rows() == N && grad.cols() == nu,
        "costates_gradient: shapes");
  rho.row(N) = G.row(N);
  for (Eigen::Index k = N - 1; k >= 0; --k) {
    grad.row(k).noalias() = rho.row(k + 1) * Fu.middleRows(k * n, n);
    rho.row(k).noalias() = G.row(k) + rho.row(k + 1) * Fx.middleRows(k * n, n);
  }
}

// Eq. (8) in Sherman-Morrison form with alpha_d = -gamma J, and eq. (12)'s first-order decrease
// of the clipped full step (see adjoint_update). Writes W (N, nu), returns the decrease.
double nvc_direction(double J, const Eigen::Ref<const RowMat>& p, const Eigen::Ref<const RowMat>& R_inv, double gamma,
                     const Eigen::Ref<const RowMat>& U, const Eigen::VectorXd& lo, const Eigen::VectorXd& hi, double dt,
                     Eigen::Ref<RowMat> W) {
  const Eigen::Index N = U.rows(), nu = U.cols();
  const double a = -gamma * J;
  double predicted = 0.0;
  Eigen::RowVectorXd Rp(nu);
  for (Eigen::Index k = 0; k < N; ++k) {
    Rp.noalias() = p.row(k) * R_inv;
    double s = 0.0;
    for (Eigen::Index i = 0; i < nu; ++i) s += p(k, i) * Rp(i);
    s += 1.0;
    const double c = a / s;
    for (Eigen::Index i = 0; i < nu; ++i) {
      const double w = c * Rp(i);
      W(k, i) = w;
      predicted += p(k, i) * (std::min(std::max(U(k, i) + w, lo(i)), hi(i)) - U(k, i));
    }
  }
  return -dt * predicted;
}

// NVC's settings for feedback_nvc_update, made once per controller from a dict by name
// (nvc_pin.control.compiled_update builds it): B (nv, nu), lo, hi (nu,), dt, R_inv (nu, nu), gamma,
// k, max_backtracks, dJ_min, iterations, converged_tol, until_fit, fit_ratio, step_memory,
// grow_ratio, interpolate. A missing or unknown name raises.
struct FeedbackNvcSettings {
  RowMat B, R_inv;
  Eigen::VectorXd lo, hi;
  double dt = 0.0, gamma = 0.0, k = 0.0, dJ_min = 0.0, converged_tol = 0.0, fit_ratio = 0.0, grow_ratio = 0.0;
  int max_backtracks = 0, iterations = 0;
  bool until_fit = false, step_memory = false, interpolate = false;

  explicit FeedbackNvcSettings(const bp::dict& d) {
    long taken = 0;
    auto take = [&](const char* name) {  // the setting by name; a missing one raises
      if (!d.has_key(name)) {
        const std::string what = std::string("FeedbackNvcSettings: missing setting '") + name + "'";
        check(false, what.c_str());
      }
      ++taken;
      return bp::object(d[name]);
    };
    B = bp::extract<RowMat>(take("B"));
    lo = bp::extract<Eigen::VectorXd>(take("lo"));
    hi = bp::extract<Eigen::VectorXd>(take("hi"));
    dt = bp::extract<double>(take("dt"));
    R_inv = bp::extract<RowMat>(take("R_inv"));
    gamma = bp::extract<double>(take("gamma"));
    k = bp::extract<double>(take("k"));
    max_backtracks = bp::extract<int>(take("max_backtracks"));
    dJ_min = bp::extract<double>(take("dJ_min"));
    iterations = bp::extract<int>(take("iterations"));
    converged_tol = bp::extract<double>(take("converged_tol"));
    until_fit = bp::extract<bool>(take("until_fit"));
    fit_ratio = bp::extract<double>(take("fit_ratio"));
    step_memory = bp::extract<bool>(take("step_memory"));
    grow_ratio = bp::extract<double>(take("grow_ratio"));
    interpolate = bp::extract<bool>(take("interpolate"));
    check(bp::len(d) == taken,
          "FeedbackNvcSettings: takes exactly B, lo, hi, dt, R_inv, gamma, k, max_backtracks, dJ_min, iterations, "
          "converged_tol, until_fit, fit_ratio, step_memory, grow_ratio, interpolate");
    const Eigen::Index nu = B.cols();
    check(lo.size() == nu && hi.size() == nu && R_inv.rows() == nu && R_inv.cols() == nu,
          "FeedbackNvcSettings: B (nv, nu), lo, hi (nu,), R_inv (nu, nu)");
    check(iterations >= 1 && max_backtracks >= 0 && k > 0.0 && k < 1.0 && dt > 0.0,
          "FeedbackNvcSettings: iterations >= 1, max_backtracks >= 0, 0 < k < 1, dt > 0");
  }
};

// What feedback_nvc_update did (UpdateInfo in nvc_pin.control.base, by name): status (0 ok,
// 1 converged, 2 no decrease, 3 non-finite), the costs of the default and of the kept plan, the
// iterations, whether a step was accepted and its backtracks, the cost evaluations, the step
// memory after it (beta_prev, last_ratio) and beta0, the first beta of the last line search.
struct FeedbackNvcResult {
  int status = 0, iterations = 0, backtracks = -1, evaluations = 0, beta_prev = 0, beta0 = 0;
  double J_default = 0.0, J = 0.0, last_ratio = 1.0;
  bool accepted = false;
};

// After the first candidate of a line search failed: the parabola phi(s) = J - pred s + c s^2
// through J at s = 0 with eq. (12)'s slope -pred (the full step's first-order decrease) and
// J_s at the failed step s; the first beta >= next with k^beta <= its minimiser (next when
// phi is not convex or J_s is not finite): the halvings the model says would fail are skipped.
inline int interpolated_beta(double J, double pred, double s, double J_s, double k, int next) {
  if (!std::isfinite(J_s) || !(pred > 0.0)) return next;
  const double c = (J_s - J + pred * s) / (s * s);
  if (!(c > 0.0)) return next;
  const double s_star = pred / (2.0 * c);
  if (!(s_star > 0.0)) return next;
  const double beta = std::ceil(std::log(s_star) / std::log(k) - 1e-9);
  return beta > next ? static_cast<int>(std::min(beta, 1e6)) : next;
}

// Status codes of feedback_nvc_update (UpdateStatus in nvc_pin/control/status.py, by nvc_pin/control/compiled_update.py).
enum FeedbackNvcStatus { kOk = 0, kConverged = 1, kNoDecrease = 2, kNonfinite = 3 };

// Algorithm I from the plan (N, nu), written back with the kept plan: up to s.iterations times eq. (8)
// (nvc_direction) and the line search u = clip(v + k^beta w), beta = beta0, beta0 + 1, ..., accepting
// when J - J(u) > dJ_min. With until_fit, no further iteration once an accepted step achieved at
// least fit_ratio of its first-order predicted decrease (eq. (12)); with interpolate, the second
// candidate of a search is the one interpolated_beta() gives instead of beta0 + 1. beta0 = 0
// (Algorithm I), or with step_memory the trust-region start from the memory (beta_prev, last_ratio):
// beta_prev - 1 when last_ratio >= grow_ratio, else beta_prev; each accepted step updates the memory.
// The Evaluator holds the trajectories:
//   bool sensitivity(const RowMat& plan, bool first, double& J, RowMat& p): J and p = (dJ/dv) / dt of
//     the current plan (first: roll it out first; else it is the kept candidate); false when not finite;
//   double candidate(const RowMat& trial, double bound): J of a candidate plan (+inf when not finite),
//     or any value >= bound once the candidate's J is certain to reach bound (an exact early
//     rejection; bound = +inf asks for J itself);
//   void keep(): the last candidate becomes the current trajectory; double current_J().
// With early_rejection the bound of a candidate is J(v) - dJ_min (except the first of a search that
// interpolates, whose J the interpolation needs), which rejects exactly the candidates the test would.
template <class Evaluator>
FeedbackNvcResult algorithm_one(Evaluator& ev, RowMat& plan, const FeedbackNvcSettings& s, int beta_prev,
                                double last_ratio, bool early_rejection) {
  const Eigen::Index N = plan.rows(), nu = plan.cols();
  const double inf = std::numeric_limits<double>::infinity();
  RowMat trial(N, nu), p(N, nu), W(N, nu);
  const RowMat lo = s.lo.transpose().replicate(N, 1), hi = s.hi.transpose().replicate(N, 1);
  double J = 0.0;
  const bool finite = ev.sensitivity(plan, true, J, p);
  FeedbackNvcResult r;
  r.J_default = r.J = finite ? J : inf;
  r.beta_prev = beta_prev;
  r.last_ratio = last_ratio;
  if (!finite) {
    r.status = kNonfinite;
    return r;
  }
  int status = kOk, iterations = 0, backtracks = -1, evaluations = 0, beta0 = 0;
  bool accepted = false;
  for (int it = 0; it < s.iterations; ++it) {
    const double predicted = nvc_direction(J, p, s.R_inv, s.gamma, plan, s.lo, s.hi, s.dt, W);
    iterations = it + 1;
    if (!(predicted > s.converged_tol * std::abs(J))) {
      status = accepted ? kOk : kConverged;
      break;
    }
    beta0 = !s.step_memory ? 0 : (last_ratio >= s.grow_ratio ? std::max(0, beta_prev - 1) : beta_prev);
    int beta = beta0;
    bool found = false;
    double Jc = inf;
    while (beta <= s.max_backtracks) {
      const double step = std::pow(s.k, beta);  // k**beta as in the Python loop
      trial = (plan + step * W).cwiseMax(lo).cwiseMin(hi);
      ++evaluations;
      const bool interpolating = s.interpolate && beta == beta0;
      Jc = ev.candidate(trial, (early_rejection && !interpolating) ? J - s.dJ_min : inf);
      if (std::isfinite(Jc) && J - Jc > s.dJ_min) {
        found = true;
        break;
      }
      const int next = beta + 1;
      beta = interpolating ? interpolated_beta(J, predicted, step, Jc, s.k, next) : next;
    }
    if (!found) {
      status = accepted ? kOk : kNoDecrease;
      break;
    }
    // the actual against eq. (12)'s first-order decrease of the accepted step
    const double pred = -s.dt * (p.array() * (trial - plan).array()).sum();
    const double ratio = pred > 0.0 ? (J - Jc) / pred : 0.0;
    if (s.step_memory) {
      last_ratio = ratio;
      beta_prev = beta;
    }
    plan.swap(trial);
    ev.keep();
    accepted = true;
    backtracks = beta;
    if (it + 1 == s.iterations || (s.until_fit && ratio >= s.fit_ratio)) break;  // the first-order model held
    if (!ev.sensitivity(plan, false, J, p)) break;  // no finite direction: keep this plan
  }
  r.status = status;
  r.J = ev.current_J();
  r.iterations = iterations;
  r.accepted = accepted;
  r.backtracks = backtracks;
  r.evaluations = evaluations;
  r.beta_prev = beta_prev;
  r.last_ratio = last_ratio;
  r.beta0 = beta0;
  return r;
}
