// The definitions of pin_calls.hpp's functions on contacts (constrained and impulse dynamics) and of
// computeFrameJacobian, calling the instantiations that libpinocchio_default holds compiled.
//
// These algorithms are declared `inline` in Pinocchio's headers, and an inline function is
// instantiated wherever its definition is seen, `extern template` or not (pin_calls.hpp): including
// their headers here cost 123 s of g++ -O2 for four calls. So this file includes none of them: it
// declares the function templates as Pinocchio's headers do (the same template and parameter lists,
// hence the same symbols), and the linker takes the library's exported instantiations on
// Eigen::VectorXd, Eigen::MatrixXd, Matrix6x and std::allocator. A declaration that differs from
// Pinocchio's would leave an undefined symbol, which the module's import reports (the test suite and
// `python -m nvc_pin.backends.native --require` import every module).
#include "pin_calls.hpp"

namespace pinocchio {

template <typename Scalar, int Options, template <typename, int> class JointCollectionTpl, class ConstraintModel,
          class ConstraintModelAllocator, class ConstraintData, class ConstraintDataAllocator>
void initConstraintDynamics(const ModelTpl<Scalar, Options, JointCollectionTpl>& model,
                            DataTpl<Scalar, Options, JointCollectionTpl>& data,
                            const std::vector<ConstraintModel, ConstraintModelAllocator>& contact_models,
                            const std::vector<ConstraintData, ConstraintDataAllocator>& contact_datas);

template <typename Scalar, int Options, template <typename, int> class JointCollectionTpl, typename ConfigVectorType,
          typename TangentVectorType1, typename TangentVectorType2, class ConstraintModelAllocator,
          class ConstraintDataAllocator>
const typename DataTpl<Scalar, Options, JointCollectionTpl>::TangentVectorType& constraintDynamics(
    const ModelTpl<Scalar, Options, JointCollectionTpl>& model, DataTpl<Scalar, Options, JointCollectionTpl>& data,
    const Eigen::MatrixBase<ConfigVectorType>& q, const Eigen::MatrixBase<TangentVectorType1>& v,
    const Eigen::MatrixBase<TangentVectorType2>& tau,
    const std::vector<RigidConstraintModelTpl<Scalar, Options>, ConstraintModelAllocator>& contact_models,
    std::vector<RigidConstraintDataTpl<Scalar, Options>, ConstraintDataAllocator>& contact_datas,
    ProximalSettingsTpl<Scalar>& settings);

template <typename Scalar, int Options, template <typename, int> class JointCollectionTpl,
          class ConstraintModelAllocator, class ConstraintDataAllocator>
void computeConstraintDynamicsDerivatives(
    const ModelTpl<Scalar, Options, JointCollectionTpl>& model, DataTpl<Scalar, Options, JointCollectionTpl>& data,
    const std::vector<RigidConstraintModelTpl<Scalar, Options>, ConstraintModelAllocator>& contact_models,
    std::vector<RigidConstraintDataTpl<Scalar, Options>, ConstraintDataAllocator>& contact_data,
    const ProximalSettingsTpl<Scalar>& settings);

template <typename Scalar, int Options, template <typename, int> class JointCollectionTpl, typename ConfigVectorType,
          typename TangentVectorType1, class ConstraintModelAllocator, class ConstraintDataAllocator>
const typename DataTpl<Scalar, Options, JointCollectionTpl>::TangentVectorType& impulseDynamics(
    const ModelTpl<Scalar, Options, JointCollectionTpl>& model, DataTpl<Scalar, Options, JointCollectionTpl>& data,
    const Eigen::MatrixBase<ConfigVectorType>& q, const Eigen::MatrixBase<TangentVectorType1>& v_before,
    const std::vector<RigidConstraintModelTpl<Scalar, Options>, ConstraintModelAllocator>& contact_models,
    std::vector<RigidConstraintDataTpl<Scalar, Options>, ConstraintDataAllocator>& contact_datas,
    const Scalar r_coeff, const ProximalSettingsTpl<Scalar>& settings);

template <typename Scalar, int Options, template <typename, int> class JointCollectionTpl, typename ConfigVectorType,
          typename Matrix6xLike>
void computeFrameJacobian(const ModelTpl<Scalar, Options, JointCollectionTpl>& model,
                          DataTpl<Scalar, Options, JointCollectionTpl>& data,
                          const Eigen::MatrixBase<ConfigVectorType>& q, const FrameIndex frame_id,
                          const ReferenceFrame reference_frame, const Eigen::MatrixBase<Matrix6xLike>& J);

}  // namespace pinocchio

namespace pin_calls {

using CModel = pinocchio::RigidConstraintModel;
using CData = pinocchio::RigidConstraintData;

void compute_frame_jacobian(const Model& m, Data& d, const Vec& q, pinocchio::FrameIndex f,
                            pinocchio::ReferenceFrame rf, Matrix6x& J) {
  pinocchio::computeFrameJacobian<double, 0, pinocchio::JointCollectionDefaultTpl, Vec, Matrix6x>(m, d, q, f, rf, J);
}
void init_constraint_dynamics(const Model& m, Data& d, const CModels& cms, const CDatas& cds) {
  pinocchio::initConstraintDynamics<double, 0, pinocchio::JointCollectionDefaultTpl, CModel, CModels::allocator_type,
                                    CData, CDatas::allocator_type>(m, d, cms, cds);
}
const Vec& constraint_dynamics(const Model& m, Data& d, const Vec& q, const Vec& v, const Vec& tau,
                               const CModels& cms, CDatas& cds, Settings& settings) {
  return pinocchio::constraintDynamics<double, 0, pinocchio::JointCollectionDefaultTpl, Vec, Vec, Vec,
                                       CModels::allocator_type, CDatas::allocator_type>(m, d, q, v, tau, cms, cds,
                                                                                         settings);
}
void constraint_dynamics_derivatives(const Model& m, Data& d, const CModels& cms, CDatas& cds, Settings& settings) {
  pinocchio::computeConstraintDynamicsDerivatives<double, 0, pinocchio::JointCollectionDefaultTpl,
                                                  CModels::allocator_type, CDatas::allocator_type>(m, d, cms, cds,
                                                                                                   settings);
}
const Vec& impulse_dynamics(const Model& m, Data& d, const Vec& q, const Vec& v, const CModels& cms, CDatas& cds,
                            double r, const Settings& settings) {
  return pinocchio::impulseDynamics<double, 0, pinocchio::JointCollectionDefaultTpl, Vec, Vec,
                                    CModels::allocator_type, CDatas::allocator_type>(m, d, q, v, cms, cds, r,
                                                                                      settings);
}

}  // namespace pin_calls
