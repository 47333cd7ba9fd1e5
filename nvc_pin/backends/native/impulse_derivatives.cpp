// computeImpulseDynamicsDerivatives, which libpinocchio_default does not hold compiled (pin_calls.hpp):
// instantiated here once, in a translation unit of its own that compiles in parallel with the
// module's others, and linked into the modules that call it (hybrid_sweeps).
#include "pin_calls.hpp"

#include <pinocchio/algorithm/impulse-dynamics-derivatives.hpp>

namespace pin_calls {

void impulse_dynamics_derivatives(const Model& m, Data& d, const CModels& cms, CDatas& cds, double r,
                                  const Settings& settings) {
  pinocchio::computeImpulseDynamicsDerivatives(m, d, cms, cds, r, settings);
}

}  // namespace pin_calls
