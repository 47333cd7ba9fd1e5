// Compiled hot loops of nvc_pin: semi-implicit Euler rollouts and derivative sweeps over a
// horizon, calling Pinocchio's C++ algorithms directly (no Python call per step).
//
// Arithmetic mirrors nvc_pin/discretization.py exactly (ABA in the WORLD convention as
// pinocchio::computeABADerivatives uses it; a = ddq * dt; v' = v + a; q' = q (+) v' dt),
// so the states match the pure-Python path. Arrays are C-contiguous numpy arrays:
// X (N+1, nq+nv), tau (N, nv), and per-step matrices stacked as (N*nv, nv).
#include <boost/python.hpp>
#include <eigenpy/eigenpy.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/aba-derivatives.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>

namespace bp = boost::python;
using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using pinocchio::Data;
using pinocchio::Model;

static void check(bool ok, const char* what) {
  if (!ok) {
    PyErr_SetString(PyExc_ValueError, what);
    bp::throw_error_already_set();
  }
}

// States X[1..N] from X[0] under generalized forces tau (aba only).
void rollout(const Model& m, Data& d, Eigen::Ref<const RowMat> tau, double dt, Eigen::Ref<RowMat> X) {
  const Eigen::Index N = tau.rows(), nq = m.nq, nv = m.nv;
  check(tau.cols() == nv && X.rows() == N + 1 && X.cols() == nq + nv, "rollout: inconsistent shapes");
  Eigen::VectorXd q = X.row(0).head(nq).transpose(), v = X.row(0).segment(nq, nv).transpose();
  Eigen::VectorXd qn(nq), t(nv), a(nv), dq(nv);
  for (Eigen::Index k = 0; k < N; ++k) {
    t = tau.row(k).transpose();
    pinocchio::aba(m, d, q, v, t, pinocchio::Convention::WORLD);
    a = d.ddq * dt;
    v = v + a;
    dq = v * dt;
    pinocchio::integrate(m, q, dq, qn);
    q = qn;
    X.row(k + 1).head(nq) = q.transpose();
    X.row(k + 1).segment(nq, nv) = v.transpose();
  }
}

// Steps start..N-1 from X[start]: states and the step Jacobians on the tangent space,
//   F_x = [[Jq + dt Jv dv'/dq, dt Jv dv'/dv], [dv'/dq, dv'/dv]],  dv'/dq = dt da/dq,
//   dv'/dv = I + dt da/dv,  F_u = [[dt Jv dv'/du], [dv'/du]],  dv'/du = dt Minv B,
// with Jq, Jv the Jacobians of q (+) dq (identity for flat models). Fx (N*2nv, 2nv), Fu (N*2nv, nu).
void sweep(const Model& m, Data& d, Eigen::Ref<const RowMat> tau, const Eigen::Ref<const RowMat>& B, double dt,
           int start, Eigen::Ref<RowMat> X, Eigen::Ref<RowMat> Fx, Eigen::Ref<RowMat> Fu, bool flat) {
  const Eigen::Index N = tau.rows(), nq = m.nq, nv = m.nv, nu = B.cols(), n = 2 * nv;
  check(tau.cols() == nv && X.rows() == N + 1 && X.cols() == nq + nv, "sweep: inconsistent state shapes");
  check(B.rows() == nv && Fx.rows() == N * n && Fx.cols() == n && Fu.rows() == N * n && Fu.cols() == nu,
        "sweep: inconsistent Jacobian shapes");
  check(start >= 0 && start <= N, "sweep: start out of range");
  Eigen::VectorXd q = X.row(start).head(nq).transpose(), v = X.row(start).segment(nq, nv).transpose();
  Eigen::VectorXd qn(nq), t(nv), a(nv), dq(nv);
  Eigen::MatrixXd Mi(nv, nv), Jq(nv, nv), Jv(nv, nv), Fv(nv, n), Fuv(nv, nu);
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(nv, nv);
  for (Eigen::Index k = start; k < N; ++k) {
    t = tau.row(k).transpose();
    pinocchio::computeABADerivatives(m, d, q, v, t);
    Mi = d.Minv;
    Mi.triangularView<Eigen::StrictlyLower>() = Mi.transpose();
    Fv.leftCols(nv) = d.ddq_dq * dt;
    Fv.rightCols(nv) = d.ddq_dv * dt + I;
    Fuv = (Mi * B) * dt;
    a = d.ddq * dt;
    v = v + a;
    dq = v * dt;
    auto Fxk = Fx.middleRows(k * n, n);
    auto Fuk = Fu.middleRows(k * n, n);
    Fxk.bottomRows(nv) = Fv;
    Fuk.bottomRows(nv) = Fuv;
    if (flat) {
      Fxk.topRows(nv) = Fv * dt;
      Fxk.topLeftCorner(nv, nv) += I;
      Fuk.topRows(nv) = Fuv * dt;
    } else {
      Jq.setZero();
      Jv.setZero();
      pinocchio::dIntegrate(m, q, dq, Jq, pinocchio::ARG0);
      pinocchio::dIntegrate(m, q, dq, Jv, pinocchio::ARG1);
      Fxk.topRows(nv) = (Jv * Fv) * dt;
      Fxk.topLeftCorner(nv, nv) += Jq;
      Fuk.topRows(nv) = (Jv * Fuv) * dt;
    }
    pinocchio::integrate(m, q, dq, qn);
    q = qn;
    X.row(k + 1).head(nq) = q.transpose();
    X.row(k + 1).segment(nq, nv) = v.transpose();
  }
}

// Discrete adjoint: rho[N] = G[N], rho[k] = Fx[k]^T rho[k+1] + G[k]. Fx (N*n, n), G and rho (N+1, n).
void costates(const Eigen::Ref<const RowMat>& Fx, const Eigen::Ref<const RowMat>& G, Eigen::Ref<RowMat> rho) {
  const Eigen::Index n = G.cols(), N = G.rows() - 1;
  check(Fx.rows() == N * n && Fx.cols() == n && rho.rows() == N + 1 && rho.cols() == n, "costates: shapes");
  rho.row(N) = G.row(N);
  for (Eigen::Index k = N - 1; k >= 0; --k)
    rho.row(k).noalias() = G.row(k) + rho.row(k + 1) * Fx.middleRows(k * n, n);
}

BOOST_PYTHON_MODULE(_nvc_euler_sweeps) {
  eigenpy::enableEigenPy();
  eigenpy::enableEigenPySpecific<RowMat>();
  bp::def("rollout", &rollout, (bp::arg("model"), bp::arg("data"), bp::arg("tau"), bp::arg("dt"), bp::arg("X")));
  bp::def("sweep", &sweep,
          (bp::arg("model"), bp::arg("data"), bp::arg("tau"), bp::arg("B"), bp::arg("dt"), bp::arg("start"),
           bp::arg("X"), bp::arg("Fx"), bp::arg("Fu"), bp::arg("flat")));
  bp::def("costates", &costates, (bp::arg("Fx"), bp::arg("G"), bp::arg("rho")));
}
