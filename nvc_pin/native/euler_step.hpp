// One semi-implicit Euler step in the exact arithmetic of discretization.SemiImplicitEuler.step:
// ABA in the WORLD convention (as pinocchio::computeABADerivatives uses it), a = ddq dt,
// v' = v + a, q' = q (+) v' dt. Every compiled loop that integrates calls this, so their states
// equal the Python path's bit for bit. a, dq and qn are scratch vectors; x_next receives (q', v').
#pragma once

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>

namespace nvc_native {

template <class Tau, class Row>
inline void euler_step(const pinocchio::Model& m, pinocchio::Data& d, Eigen::VectorXd& q, Eigen::VectorXd& v,
                       const Tau& tau, double dt, Eigen::VectorXd& a, Eigen::VectorXd& dq, Eigen::VectorXd& qn,
                       Row x_next) {
  pinocchio::aba(m, d, q, v, tau, pinocchio::Convention::WORLD);
  a = d.ddq * dt;
  v = v + a;
  dq = v * dt;
  pinocchio::integrate(m, q, dq, qn);
  q = qn;
  x_next.head(m.nq) = q.transpose();
  x_next.segment(m.nq, m.nv) = v.transpose();
}

}  // namespace nvc_native
