// The CppAD tapes of one model's semi-implicit Euler step that codegen.cpp writes as C (its file comment
// has the step, the tangent coordinates and the functions generated). They are compiled in
// codegen_tapes.cpp, apart from the code generation, so that the two halves compile in parallel:
// each instantiates Pinocchio's algorithms or CppADCodeGen's writer on CppAD's scalar, which is
// most of the generator's compile time.
#pragma once

#include <pinocchio/codegen/cppadcg.hpp>

#include "common.hpp"

namespace nvc_codegen {

using CGD = CppAD::cg::CG<double>;
using ADCG = CppAD::AD<CGD>;
using VecAD = Eigen::Matrix<ADCG, Eigen::Dynamic, 1>;

// Tape of (d, v, tau, q, dt, q_ref) -> (chart_{q_ref}(q'), v') (codegen.cpp's file comment).
CppAD::ADFun<CGD>* tape_tangent_step(const Model& model);
// Tape of (q, v, tau, dt) -> (q', v').
CppAD::ADFun<CGD>* tape_step(const Model& model);

}  // namespace nvc_codegen
