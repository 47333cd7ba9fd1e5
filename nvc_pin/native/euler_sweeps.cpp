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

// Steps start..N-1 from X[start]: states, ABA derivatives and (non-flat models) the
// Jacobians of q (+) dq.
void sweep(const Model& m, Data& d, Eigen::Ref<const RowMat> tau, double dt, int start, Eigen::Ref<RowMat> X,
           Eigen::Ref<RowMat> dadq, Eigen::Ref<RowMat> dadv, Eigen::Ref<RowMat> Minv, Eigen::Ref<RowMat> Jq,
           Eigen::Ref<RowMat> Jv, bool flat) {
  const Eigen::Index N = tau.rows(), nq = m.nq, nv = m.nv;
  check(tau.cols() == nv && X.rows() == N + 1 && X.cols() == nq + nv, "sweep: inconsistent state shapes");
  check(dadq.rows() == N * nv && dadv.rows() == N * nv && Minv.rows() == N * nv, "sweep: inconsistent derivatives");
  check(flat || (Jq.rows() == N * nv && Jv.rows() == N * nv), "sweep: inconsistent integrate Jacobians");
  check(start >= 0 && start <= N, "sweep: start out of range");
  Eigen::VectorXd q = X.row(start).head(nq).transpose(), v = X.row(start).segment(nq, nv).transpose();
  Eigen::VectorXd qn(nq), t(nv), a(nv), dq(nv);
  Eigen::MatrixXd Mi(nv, nv), J(nv, nv);
  for (Eigen::Index k = start; k < N; ++k) {
    t = tau.row(k).transpose();
    pinocchio::computeABADerivatives(m, d, q, v, t);
    dadq.middleRows(k * nv, nv) = d.ddq_dq;
    dadv.middleRows(k * nv, nv) = d.ddq_dv;
    Mi = d.Minv;
    Mi.triangularView<Eigen::StrictlyLower>() = Mi.transpose();
    Minv.middleRows(k * nv, nv) = Mi;
    a = d.ddq * dt;
    v = v + a;
    dq = v * dt;
    if (!flat) {
      J.setZero();
      pinocchio::dIntegrate(m, q, dq, J, pinocchio::ARG0);
      Jq.middleRows(k * nv, nv) = J;
      J.setZero();
      pinocchio::dIntegrate(m, q, dq, J, pinocchio::ARG1);
      Jv.middleRows(k * nv, nv) = J;
    }
    pinocchio::integrate(m, q, dq, qn);
    q = qn;
    X.row(k + 1).head(nq) = q.transpose();
    X.row(k + 1).segment(nq, nv) = v.transpose();
  }
}

BOOST_PYTHON_MODULE(_nvc_native) {
  eigenpy::enableEigenPy();
  eigenpy::enableEigenPySpecific<RowMat>();
  bp::def("rollout", &rollout, (bp::arg("model"), bp::arg("data"), bp::arg("tau"), bp::arg("dt"), bp::arg("X")));
  bp::def("sweep", &sweep,
          (bp::arg("model"), bp::arg("data"), bp::arg("tau"), bp::arg("dt"), bp::arg("start"), bp::arg("X"),
           bp::arg("dadq"), bp::arg("dadv"), bp::arg("Minv"), bp::arg("Jq"), bp::arg("Jv"), bp::arg("flat")));
}
