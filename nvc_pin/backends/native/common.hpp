// What every compiled module of nvc_pin shares: the array types of its numpy interface
// (C-contiguous, so row-major) and the typed error for inconsistent arguments.
#pragma once

#include <boost/python.hpp>
#include <eigenpy/eigenpy.hpp>
#include <pinocchio/multibody.hpp>

namespace bp = boost::python;
using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using pinocchio::Data;
using pinocchio::Model;

// Raise ValueError(what) in Python unless ok.
inline void check(bool ok, const char* what) {
  if (!ok) {
    PyErr_SetString(PyExc_ValueError, what);
    bp::throw_error_already_set();
  }
}
