// The tapes of codegen_tapes.hpp: Pinocchio's templated algorithms (aba in the WORLD convention,
// integrate) recorded on a CppAD tape with CppAD::cg::CG<double> values.
//
// Only flat models are generated (vector-space and SO(2) joints, see tangent_chart), so the model is
// copied into a joint collection of those 12 joint types (FlatJoints, with the mimic joint that
// Pinocchio's model needs in every collection, unused) before it is taped: Pinocchio's
// algorithms are then instantiated on CppAD's scalar for 12 joint types instead of the default
// collection's 25 (with the composite and mimic joints), which is most of the generator's compile
// time. The copy has the same joints, in the same order, with the same placements, inertias and
// armature, so the tape records the same operations.
#include "codegen_tapes.hpp"

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>

namespace nvc_codegen {

// The 12 flat joint types and the mimic joint, as models (KIND = Model) or as their data (KIND = Data).
#define NVC_FLAT_JOINTS(KIND)                                                                                     \
  pinocchio::Joint##KIND##RevoluteTpl<Scalar, Options, 0>, pinocchio::Joint##KIND##RevoluteTpl<Scalar, Options, 1>, \
      pinocchio::Joint##KIND##RevoluteTpl<Scalar, Options, 2>, pinocchio::Joint##KIND##RevoluteUnalignedTpl<Scalar, Options>, \
      pinocchio::Joint##KIND##RevoluteUnboundedTpl<Scalar, Options, 0>,                                           \
      pinocchio::Joint##KIND##RevoluteUnboundedTpl<Scalar, Options, 1>,                                           \
      pinocchio::Joint##KIND##RevoluteUnboundedTpl<Scalar, Options, 2>,                                           \
      pinocchio::Joint##KIND##RevoluteUnboundedUnalignedTpl<Scalar, Options>,                                     \
      pinocchio::Joint##KIND##PrismaticTpl<Scalar, Options, 0>, pinocchio::Joint##KIND##PrismaticTpl<Scalar, Options, 1>, \
      pinocchio::Joint##KIND##PrismaticTpl<Scalar, Options, 2>, pinocchio::Joint##KIND##PrismaticUnalignedTpl<Scalar, Options>, \
      boost::recursive_wrapper<pinocchio::Joint##KIND##MimicTpl<Scalar, Options, FlatJoints>>

template <typename _Scalar, int _Options>
struct FlatJoints {
  typedef _Scalar Scalar;
  static constexpr int Options = _Options;
  typedef boost::variant<NVC_FLAT_JOINTS(Model)> JointModelVariant;
  typedef boost::variant<NVC_FLAT_JOINTS(Data)> JointDataVariant;
};

#undef NVC_FLAT_JOINTS

using FlatModel = pinocchio::ModelTpl<double, 0, FlatJoints>;
using FlatModelAD = pinocchio::ModelTpl<ADCG, 0, FlatJoints>;
using FlatDataAD = pinocchio::DataTpl<ADCG, 0, FlatJoints>;

// Adds one joint of the default collection to the flat model, or refuses a joint that is not flat.
struct AddFlatJoint : boost::static_visitor<pinocchio::JointIndex> {
  FlatModel& flat;
  const Model& model;
  pinocchio::JointIndex j;
  AddFlatJoint(FlatModel& f, const Model& m, pinocchio::JointIndex i) : flat(f), model(m), j(i) {}
  template <class Joint>
  pinocchio::JointIndex operator()(const Joint& joint) const {
    using Flat = typename FlatJoints<double, 0>::JointModelVariant;
    using Mimic = pinocchio::JointModelMimicTpl<double, 0, pinocchio::JointCollectionDefaultTpl>;
    constexpr bool is_flat = boost::mpl::contains<typename Flat::types, Joint>::value && !std::is_same<Joint, Mimic>::value;
    if constexpr (is_flat) {
      return flat.addJoint(model.parents[j], joint, model.jointPlacements[j], model.names[j]);
    } else {
      check(false, "generate: only flat models (vector-space and SO(2) joints) are generated");
      return 0;
    }
  }
};

// The model's joints, placements, inertias, armature and gravity in the flat collection.
static FlatModel flat_copy(const Model& model) {
  FlatModel flat;
  for (pinocchio::JointIndex j = 1; j < model.joints.size(); ++j) {
    const pinocchio::JointIndex id = boost::apply_visitor(AddFlatJoint(flat, model, j), model.joints[j].toVariant());
    flat.appendBodyToJoint(id, model.inertias[j], pinocchio::SE3::Identity());
  }
  flat.armature = model.armature;
  flat.gravity = model.gravity;
  check(flat.nq == model.nq && flat.nv == model.nv, "generate: the flat copy of the model differs in size");
  return flat;
}

// A chart of the configuration manifold around q_ref with the first derivative of
// q_ref (-) q at q = q_ref, but smooth there: q - q_ref on vector-space joints (nq = nv), and
// c_ref s - s_ref c = sin(angle - angle_ref) on SO(2) joints stored as (c, s). Pinocchio's
// difference (an arc cosine with conditional branches for SO(2)) has an infinite derivative in
// its branch not taken at q = q_ref, and reverse mode multiplies it by zero: NaN.
// Only flat models (those two kinds of joints) are generated.
static void tangent_chart(const Model& model, const VecAD& q_ref, const VecAD& q, VecAD& e) {
  for (std::size_t j = 1; j < model.joints.size(); ++j) {
    const int iq = model.joints[j].idx_q(), iv = model.joints[j].idx_v(), nqj = model.joints[j].nq(),
              nvj = model.joints[j].nv();
    if (nqj == nvj) {
      for (int i = 0; i < nvj; ++i) e[iv + i] = q[iq + i] - q_ref[iq + i];
    } else if (nqj == 2 && nvj == 1) {
      e[iv] = q_ref[iq] * q[iq + 1] - q_ref[iq + 1] * q[iq];
    } else {
      check(false, "generate: only flat models (vector-space and SO(2) joints) are generated");
    }
  }
}

// codegen.cpp's file comment and tangent_chart above.
CppAD::ADFun<CGD>* tape_tangent_step(const Model& model) {
  const int nq = model.nq, nv = model.nv, nin = 3 * nv + 2 * nq + 1;
  const FlatModelAD m = flat_copy(model).cast<ADCG>();
  FlatDataAD d(m);
  const Eigen::VectorXd q0 = pinocchio::neutral(model);
  CppAD::vector<ADCG> in(nin);
  for (int i = 0; i < nin; ++i) in[i] = 0.0;
  for (int i = 0; i < nq; ++i) in[3 * nv + i] = in[3 * nv + nq + 1 + i] = q0[i];
  in[3 * nv + nq] = 0.01;
  CppAD::Independent(in);
  VecAD dq(nv), v(nv), tau(nv), q(nq), q_ref(nq), qt(nq), qn(nq), e(nv);
  for (int i = 0; i < nv; ++i) dq[i] = in[i], v[i] = in[nv + i], tau[i] = in[2 * nv + i];
  for (int i = 0; i < nq; ++i) q[i] = in[3 * nv + i], q_ref[i] = in[3 * nv + nq + 1 + i];
  const ADCG dt = in[3 * nv + nq];
  pinocchio::integrate(m, q, dq, qt);
  pinocchio::aba(m, d, qt, v, tau, pinocchio::Convention::WORLD);
  const VecAD vn = v + d.ddq * dt;
  const VecAD step = vn * dt;
  pinocchio::integrate(m, qt, step, qn);
  tangent_chart(model, q_ref, qn, e);
  CppAD::vector<ADCG> out(2 * nv);
  for (int i = 0; i < nv; ++i) out[i] = e[i], out[nv + i] = vn[i];
  auto* fun = new CppAD::ADFun<CGD>(in, out);
  fun->optimize();
  return fun;
}

// Tape of (q, v, tau, dt) -> (q', v').
CppAD::ADFun<CGD>* tape_step(const Model& model) {
  const int nq = model.nq, nv = model.nv, nin = nq + 2 * nv + 1;
  const FlatModelAD m = flat_copy(model).cast<ADCG>();
  FlatDataAD d(m);
  const Eigen::VectorXd q0 = pinocchio::neutral(model);
  CppAD::vector<ADCG> in(nin);
  for (int i = 0; i < nin; ++i) in[i] = 0.0;
  for (int i = 0; i < nq; ++i) in[i] = q0[i];
  in[nq + 2 * nv] = 0.01;
  CppAD::Independent(in);
  VecAD q(nq), v(nv), tau(nv), qn(nq);
  for (int i = 0; i < nq; ++i) q[i] = in[i];
  for (int i = 0; i < nv; ++i) v[i] = in[nq + i], tau[i] = in[nq + nv + i];
  const ADCG dt = in[nq + 2 * nv];
  pinocchio::aba(m, d, q, v, tau, pinocchio::Convention::WORLD);
  const VecAD a = d.ddq * dt;  // the rounding of euler_step.hpp: a = ddq dt, v' = v + a
  const VecAD vn = v + a;
  const VecAD step = vn * dt;
  pinocchio::integrate(m, q, step, qn);
  CppAD::vector<ADCG> out(nq + nv);
  for (int i = 0; i < nq; ++i) out[i] = qn[i];
  for (int i = 0; i < nv; ++i) out[nq + i] = vn[i];
  auto* fun = new CppAD::ADFun<CGD>(in, out);
  fun->optimize();
  return fun;
}

}  // namespace nvc_codegen
