// Pinocchio's algorithms as plain functions for every module of nvc_pin, compiled once.
//
// Every module calls Pinocchio through these declarations, never directly, and includes no algorithm
// header: the algorithms' templates are instantiated once, in pin_calls.cpp and pin_contact.cpp, and
// the objects are linked into each module that calls them. Measured on this code (g++ 12 -O2, user
// seconds of one core): a module that calls constraintDynamics with its derivatives spends 55 s
// instantiating them, although libpinocchio_default holds them compiled (PINOCCHIO_ENABLE_TEMPLATE_
// INSTANTIATION declares them `extern template`): they are declared `inline`, and an explicit
// instantiation declaration does not stop the implicit instantiation of an inline function. The
// non-inline ones (aba) are taken from the library only when the argument types are exactly the
// instantiated ones (Eigen::Ref<const VectorXd>; aba on VectorXd arguments: 69 s against 7 s):
// the definitions below pass exactly those types.
//
// computeImpulseDynamicsDerivatives, which the library does not hold, is compiled in
// impulse_derivatives.cpp, a translation unit of its own that compiles in parallel with the others.
#pragma once

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/proximal.hpp>
#include <pinocchio/constraints.hpp>

#include <vector>

namespace pin_calls {

using Model = pinocchio::Model;
using Data = pinocchio::Data;
using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using CRef = Eigen::Ref<const Eigen::VectorXd>;
using Matrix6x = pinocchio::Data::Matrix6x;
using CModels = std::vector<pinocchio::RigidConstraintModel>;
using CDatas = std::vector<pinocchio::RigidConstraintData>;
using Settings = pinocchio::ProximalSettings;

// ddq (in d.ddq) of the free dynamics; the convention as pinocchio::aba's (LOCAL by default)
const Vec& aba(const Model& m, Data& d, const CRef& q, const CRef& v, const CRef& tau,
    pinocchio::Convention convention = pinocchio::Convention::LOCAL);
// d ddq / d(q, v, tau) in d.ddq_dq, d.ddq_dv, d.Minv (upper triangle), ABA in the WORLD convention
void aba_derivatives(const Model& m, Data& d, const CRef& q, const CRef& v, const CRef& tau);
// tau (in d.tau) = rnea(q, v, a)
const Vec& rnea(const Model& m, Data& d, const CRef& q, const CRef& v, const CRef& a);
// out = q (+) v on the configuration manifold
void integrate(const Model& m, const Vec& q, const Vec& v, Vec& out);
// out = q1 (-) q0, the tangent vector that takes q0 to q1
void difference(const Model& m, const Vec& q0, const Vec& q1, Vec& out);
// J = d(q (+) v)/dq (arg ARG0) or /dv (ARG1)
void d_integrate(const Model& m, const Vec& q, const Vec& v, Mat& J, pinocchio::ArgumentPosition arg);
// J = d(q1 (-) q0)/dq0 (ARG0) or /dq1 (ARG1)
void d_difference(const Model& m, const Vec& q0, const Vec& q1, Mat& J, pinocchio::ArgumentPosition arg);
void forward_kinematics(const Model& m, Data& d, const CRef& q);
void forward_kinematics(const Model& m, Data& d, const CRef& q, const CRef& v);
const pinocchio::SE3& update_frame_placement(const Model& m, Data& d, pinocchio::FrameIndex f);
pinocchio::Motion frame_velocity(const Model& m, const Data& d, pinocchio::FrameIndex f,
    pinocchio::ReferenceFrame rf);
// the joints' Jacobians at q (in d.J), with forward kinematics
void joint_jacobians(const Model& m, Data& d, const CRef& q);
// frame f's Jacobian from the joints' Jacobians of the last joint_jacobians call
void frame_jacobian(const Model& m, Data& d, pinocchio::FrameIndex f, pinocchio::ReferenceFrame rf,
    Matrix6x& J);
// frame f's Jacobian at q, with the kinematics it needs
void compute_frame_jacobian(const Model& m, Data& d, const Vec& q, pinocchio::FrameIndex f,
    pinocchio::ReferenceFrame rf, Matrix6x& J);
void init_constraint_dynamics(const Model& m, Data& d, const CModels& cms, const CDatas& cds);
// the constrained acceleration (d.ddq) and contact forces (cds) at (q, v) under tau
const Vec& constraint_dynamics(const Model& m, Data& d, const Vec& q, const Vec& v, const Vec& tau,
    const CModels& cms, CDatas& cds, Settings& settings);
// derivatives of the last constraint_dynamics call (d.ddq_dq, d.ddq_dv, d.ddq_dtau)
void constraint_dynamics_derivatives(const Model& m, Data& d, const CModels& cms, CDatas& cds,
    Settings& settings);
// the velocity after an impulse (d.dq_after) at (q, v-), restitution r
const Vec& impulse_dynamics(const Model& m, Data& d, const Vec& q, const Vec& v, const CModels& cms,
    CDatas& cds, double r, const Settings& settings);
// derivatives of the last impulse_dynamics call (impulse_derivatives.cpp: d.ddq_dq, d.ddq_dv, ...)
void impulse_dynamics_derivatives(const Model& m, Data& d, const CModels& cms, CDatas& cds, double r,
    const Settings& settings);
}  // namespace pin_calls
