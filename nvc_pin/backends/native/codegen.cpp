// Source-code generation of one semi-implicit Euler step of a Pinocchio model (CppADCodeGen).
//
// Pinocchio's own templated algorithms (aba in the WORLD convention, integrate, difference)
// are recorded on a CppAD tape with CppAD::cg::CG<double> values and differentiated by CppAD;
// CppADCodeGen then writes the operation graph as straight-line C. The step is the one of
// discretization.SemiImplicitEuler:  a = aba(q, v, tau),  v' = v + a dt,  q' = q (+) v' dt.
//
// Tangent coordinates (Pinocchio's local convention, the ordering (dq, dv) of F_x):
//   the step is taped as  (d, v, tau; q, dt, q_ref)  ->  (chart_{q_ref}(q'(q (+) d, v, tau)), v'),
// with a chart whose first derivative at q_ref is that of q_ref (-) . (see tangent_chart),
// and differentiated at d = 0 with q_ref = q' (the state the rollout computed), which gives
// F_x = d(q', v')/d(d, v) on the tangent spaces and F_tau = d(q', v')/d(tau).
//
// The generated C (see generate(); two parts, "step" and "jac") has three functions, all
// void f(const double* x, double* y):
//   nvc_step  x = [q (nq), v (nv), tau (nv), dt]                  y = [q' (nq), v' (nv)]
//   nvc_vjp   x = [q, v, tau, dt, q' (nq), lam_q (nv), lam_v (nv)]  y = [F_x^T lam (2nv), F_tau^T lam (nv)]
//   nvc_jac   x = [q, v, tau, dt, q' (nq)]                         y = [F_x (2nv x 2nv), F_tau (2nv x nv)],
//                                                                      row-major
// nvc_vjp is one reverse sweep (the costate recursion of eq. (6) needs only F_x^T lam and
// F_u^T lam, never F_x itself); nvc_jac is the full Jacobian an iLQR's Riccati pass needs.
#include <pinocchio/codegen/cppadcg.hpp>

#include "common.hpp"
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>

#include <sstream>
#include <string>
#include <vector>

namespace {

using CGD = CppAD::cg::CG<double>;
using ADCG = CppAD::AD<CGD>;
using VecAD = Eigen::Matrix<ADCG, Eigen::Dynamic, 1>;

// The C function `name` computing outputs `y` of the handler's variables x.
std::string c_function(const std::string& name, CppAD::cg::CodeHandler<double>& handler, CppAD::vector<CGD>& y) {
  CppAD::cg::LanguageC<double> lang("double");
  CppAD::cg::LangCDefaultVariableNameGenerator<double> names("y", "x", "v", "a");
  std::ostringstream body;
  handler.generateCode(body, lang, y, names);
  const std::size_t temps = handler.getTemporaryVariableCount(), arrays = names.getMaxTemporaryArrayVariableID();
  std::ostringstream out;
  out << "void " << name << "(const double* x, double* y) {\n   double v[" << (temps > 0 ? temps : 1) << "];\n";
  if (arrays > 0) out << "   double a[" << arrays << "];\n";
  out << body.str() << "}\n\n";
  return out.str();
}

// A chart of the configuration manifold around q_ref with the first derivative of
// q_ref (-) q at q = q_ref, but smooth there: q - q_ref on vector-space joints (nq = nv), and
// c_ref s - s_ref c = sin(angle - angle_ref) on SO(2) joints stored as (c, s). Pinocchio's
// difference (an arc cosine with conditional branches for SO(2)) has an infinite derivative in
// its branch not taken at q = q_ref, and reverse mode multiplies it by zero: NaN.
// Only flat models (those two kinds of joints) are generated.
void tangent_chart(const Model& model, const VecAD& q_ref, const VecAD& q, VecAD& e) {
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

// Tape of (d, v, tau, q, dt, q_ref) -> (chart_{q_ref}(q'), v') (see the file comment and
// tangent_chart).
CppAD::ADFun<CGD>* tape_tangent_step(const Model& model) {
  const int nq = model.nq, nv = model.nv, nin = 3 * nv + 2 * nq + 1;
  const pinocchio::ModelTpl<ADCG> m = model.cast<ADCG>();
  pinocchio::DataTpl<ADCG> d(m);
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
  const pinocchio::ModelTpl<ADCG> m = model.cast<ADCG>();
  pinocchio::DataTpl<ADCG> d(m);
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

// The tangent tape's inputs from the generated function's x = [q, v, tau, dt, q'] (d = 0).
CppAD::vector<CGD> tangent_inputs(const CppAD::vector<CGD>& x, int nq, int nv) {
  CppAD::vector<CGD> in(3 * nv + 2 * nq + 1);
  for (int i = 0; i < nv; ++i) in[i] = CGD(0.0), in[nv + i] = x[nq + i], in[2 * nv + i] = x[nq + nv + i];
  for (int i = 0; i < nq; ++i) in[3 * nv + i] = x[i], in[3 * nv + nq + 1 + i] = x[nq + 2 * nv + 1 + i];
  in[3 * nv + nq] = x[nq + 2 * nv];
  return in;
}

}  // namespace

// C source for `model` (see the file comment): part "step" has nvc_step and nvc_vjp (all a
// rollout and NVC's costates need), part "jac" has nvc_jac (several times larger: compiled
// only when a derivative sweep asks for it).
std::string generate(const Model& model, const std::string& part) {
  check(part == "step" || part == "jac", "generate: part must be \"step\" or \"jac\"");
  const int nq = model.nq, nv = model.nv, n = 2 * nv;
  check(nv >= 1, "generate: the model has no degree of freedom");
  for (std::size_t j = 1; j < model.joints.size(); ++j) {  // before taping: an error must not leave a tape open
    const int nqj = model.joints[j].nq(), nvj = model.joints[j].nv();
    check(nqj == nvj || (nqj == 2 && nvj == 1),
          "generate: only flat models (vector-space and SO(2) joints) are generated");
  }
  std::ostringstream src;
  src << "/* semi-implicit Euler step of a Pinocchio model (nq = " << nq << ", nv = " << nv
      << "), part " << part << ", generated by nvc_pin/backends/native/codegen.cpp */\n#include <math.h>\n\n";
  if (part == "step") {
    std::unique_ptr<CppAD::ADFun<CGD>> fun(tape_step(model));
    CppAD::cg::CodeHandler<double> handler;
    CppAD::vector<CGD> x(nq + 2 * nv + 1);
    handler.makeVariables(x);
    CppAD::vector<CGD> y = fun->Forward(0, x);
    src << c_function("nvc_step", handler, y);
  }
  std::unique_ptr<CppAD::ADFun<CGD>> fun(tape_tangent_step(model));
  if (part == "step") {
    CppAD::cg::CodeHandler<double> handler;
    CppAD::vector<CGD> x(2 * nq + 4 * nv + 1);
    handler.makeVariables(x);
    fun->Forward(0, tangent_inputs(x, nq, nv));
    CppAD::vector<CGD> lam(n);
    for (int i = 0; i < n; ++i) lam[i] = x[2 * nq + 2 * nv + 1 + i];
    const CppAD::vector<CGD> g = fun->Reverse(1, lam);  // d(lam^T out)/d(in)
    CppAD::vector<CGD> y(3 * nv);
    for (int i = 0; i < 3 * nv; ++i) y[i] = g[i];  // (d, v, tau): the first 3 nv inputs
    src << c_function("nvc_vjp", handler, y);
  } else {
    CppAD::cg::CodeHandler<double> handler;
    CppAD::vector<CGD> x(2 * nq + 2 * nv + 1);
    handler.makeVariables(x);
    const CppAD::vector<CGD> in = tangent_inputs(x, nq, nv);
    const std::size_t nin = in.size();
    const CppAD::vector<CGD> jac = fun->Jacobian(in);  // (n, nin) row-major
    CppAD::vector<CGD> y(n * n + n * nv);
    for (int r = 0; r < n; ++r) {
      for (int c = 0; c < n; ++c) y[r * n + c] = jac[r * nin + c];
      for (int c = 0; c < nv; ++c) y[n * n + r * nv + c] = jac[r * nin + n + c];
    }
    src << c_function("nvc_jac", handler, y);
  }
  return src.str();
}

BOOST_PYTHON_MODULE(_nvc_codegen) {
  eigenpy::enableEigenPy();
  bp::def("generate", &generate, (bp::arg("model"), bp::arg("part")),
          "C source for this model: part 'step' = the semi-implicit Euler step nvc_step and its vector-Jacobian "
          "product nvc_vjp, part 'jac' = its Jacobian nvc_jac (see nvc_pin/backends/native/codegen.cpp).");
}
