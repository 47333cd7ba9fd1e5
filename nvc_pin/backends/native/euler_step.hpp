// One semi-implicit Euler step in the exact arithmetic of SemiImplicitEuler.step (nvc_pin/dynamics/euler.py):
// ABA in the WORLD convention (as pinocchio::computeABADerivatives uses it), a = ddq dt,
// v' = v + a, q' = q (+) v' dt. Every compiled loop that integrates calls this, so their states
// equal the Python path's bit for bit. a, dq and qn are scratch vectors; x_next receives (q', v').
// GeneratedEulerStep below is the same step as a model's generated C (nvc_pin/backends/generated.py).
#pragma once

#include "pin_calls.hpp"

namespace nvc_native {

template <class Tau, class Row>
inline void euler_step(const pinocchio::Model& m, pinocchio::Data& d, Eigen::VectorXd& q, Eigen::VectorXd& v,
                       const Tau& tau, double dt, Eigen::VectorXd& a, Eigen::VectorXd& dq, Eigen::VectorXd& qn,
                       Row x_next) {
  pin_calls::aba(m, d, q, v, tau, pinocchio::Convention::WORLD);
  a = d.ddq * dt;
  v = v + a;
  dq = v * dt;
  pin_calls::integrate(m, q, dq, qn);
  q = qn;
  x_next.head(m.nq) = q.transpose();
  x_next.segment(m.nq, m.nv) = v.transpose();
}

}  // namespace nvc_native

namespace nvc_native {

// A generated Euler step (nvc_pin/backends/native/codegen.cpp, compiled per model by
// nvc_pin/backends/generated.py): void f(const double* x, double* y), x = [q, v, tau, dt],
// y = [q', v'], called by address (0: none). It keeps its input buffer, allocated once.
class GeneratedEulerStep {
 public:
  GeneratedEulerStep(std::size_t address, Eigen::Index nq, Eigen::Index nv)
      : fn_(reinterpret_cast<void (*)(const double*, double*)>(address)), nq_(nq), nv_(nv), in_(nq + 2 * nv + 1) {}
  explicit operator bool() const { return fn_ != nullptr; }
  // x_next (nq + nv contiguous doubles) <- the step from (q, v) under tau; column vectors.
  template <class Q, class V, class T>
  void operator()(const Q& q, const V& v, const T& tau, double dt, double* x_next) {
    in_.head(nq_) = q;
    in_.segment(nq_, nv_) = v;
    in_.segment(nq_ + nv_, nv_) = tau;
    in_[nq_ + 2 * nv_] = dt;
    fn_(in_.data(), x_next);
  }
  // The input of the last call, [q, v, tau, dt].
  const Eigen::VectorXd& input() const { return in_; }

 private:
  void (*fn_)(const double*, double*);
  Eigen::Index nq_, nv_;
  Eigen::VectorXd in_;
};

}  // namespace nvc_native
