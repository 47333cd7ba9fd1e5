// The definitions of pin_calls.hpp's functions on the free dynamics, configurations and frames, each
// passing exactly the argument types that libpinocchio_default holds compiled (pin_calls.hpp).
#include "pin_calls.hpp"

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/aba-derivatives.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>

namespace pin_calls {

const Vec& aba(const Model& m, Data& d, const CRef& q, const CRef& v, const CRef& tau,
    pinocchio::Convention convention) {
  return pinocchio::aba(m, d, q, v, tau, convention);
}
void aba_derivatives(const Model& m, Data& d, const CRef& q, const CRef& v, const CRef& tau) {
  pinocchio::computeABADerivatives(m, d, q, v, tau);
}
const Vec& rnea(const Model& m, Data& d, const CRef& q, const CRef& v, const CRef& a) {
  return pinocchio::rnea(m, d, q, v, a);
}
void integrate(const Model& m, const Vec& q, const Vec& v, Vec& out) { pinocchio::integrate(m, q, v, out); }
void difference(const Model& m, const Vec& q0, const Vec& q1, Vec& out) {
  pinocchio::difference(m, q0, q1, out);
}
void d_integrate(const Model& m, const Vec& q, const Vec& v, Mat& J, pinocchio::ArgumentPosition arg) {
  pinocchio::dIntegrate(m, q, v, J, arg);
}
void d_difference(const Model& m, const Vec& q0, const Vec& q1, Mat& J, pinocchio::ArgumentPosition arg) {
  pinocchio::dDifference(m, q0, q1, J, arg);
}
void forward_kinematics(const Model& m, Data& d, const CRef& q) { pinocchio::forwardKinematics(m, d, q); }
void forward_kinematics(const Model& m, Data& d, const CRef& q, const CRef& v) {
  pinocchio::forwardKinematics(m, d, q, v);
}
const pinocchio::SE3& update_frame_placement(const Model& m, Data& d, pinocchio::FrameIndex f) {
  return pinocchio::updateFramePlacement(m, d, f);
}
pinocchio::Motion frame_velocity(const Model& m, const Data& d, pinocchio::FrameIndex f,
    pinocchio::ReferenceFrame rf) {
  return pinocchio::getFrameVelocity(m, d, f, rf);
}
void joint_jacobians(const Model& m, Data& d, const CRef& q) { pinocchio::computeJointJacobians(m, d, q); }
void frame_jacobian(const Model& m, Data& d, pinocchio::FrameIndex f, pinocchio::ReferenceFrame rf,
    Matrix6x& J) {
  pinocchio::getFrameJacobian(m, d, f, rf, J);
}

}  // namespace pin_calls
