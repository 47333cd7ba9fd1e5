#!/usr/bin/env bash
# Create (or check) the separate virtual environment for the Crocoddyl peer benchmark.
#
#   bash benchmarks/crocoddyl_env.sh [VENV_DIR]        # default /work/venv-croc
#   VENV_DIR/bin/python benchmarks/peers/crocoddyl_cartpole.py --json croc.json      # the peer alone
#   nvc-pin bench cartpole --crocoddyl-python VENV_DIR/bin/python                 # beside NVC and iLQR
#
# Why a separate venv: the crocoddyl 3.2.1 wheel is binary-incompatible with pin 4.1 (which nvc_pin
# needs): beside pin 4.1 its dynamics are silently wrong. Beside pin 4.0.0 / libpinocchio 4.0.0 it
# matches pin.aba exactly. The pins below are the set that resolved and was checked (2026-12, Python 3.11,
# x86_64). Idempotent: an existing venv with these versions is left alone; a partial or mismatched
# one is repaired by re-running pip with the same pins. Ends with a dynamics check against pin.aba.
set -euo pipefail

VENV="${1:-${VENV_CROC:-/work/venv-croc}}"
PY="${PYTHON:-python3}"
# The full resolved set (pip freeze of a working venv), so that another machine gets the same binaries.
PINS=(
  "crocoddyl==3.2.1" "libcrocoddyl==3.2.1"
  "pin==4.0.0" "libpinocchio==4.0.0"
  "coal==3.0.3" "libcoal==3.0.3" "eigenpy==3.13.0"
  "numpy==2.4.6"
  "cmeel==0.62.0" "cmeel-assimp==6.0.5" "cmeel-boost==1.90.0" "cmeel-console-bridge==1.0.2.3"
  "cmeel-octomap==1.10.0" "cmeel-qhull==8.0.2.1" "cmeel-tinyxml2==11.0.0" "cmeel-urdfdom==6.0.0"
  "cmeel-zlib==1.3.2" "jrl-cmakemodules==2.1.0"
  "example-robot-data==5.0.0" "example-robot-data-loaders==5.0.0"
)

if [ ! -x "$VENV/bin/python" ]; then
  echo "creating venv $VENV"
  "$PY" -m venv "$VENV"
fi

want_ok() {
  "$VENV/bin/python" - "${PINS[@]}" <<'PY'
import sys
from importlib import metadata
for spec in sys.argv[1:]:
    name, ver = spec.split("==")
    try:
        if metadata.version(name) != ver:
            sys.exit(1)
    except metadata.PackageNotFoundError:
        sys.exit(1)
PY
}

if want_ok; then
  echo "venv $VENV already has the pinned versions"
else
  "$VENV/bin/python" -m pip install --upgrade pip >/dev/null
  "$VENV/bin/python" -m pip install "${PINS[@]}"
fi

# Trust nothing before this: Crocoddyl's free-forward dynamics against pin.aba on random states.
"$VENV/bin/python" - <<'PY'
import numpy as np, pinocchio as pin, crocoddyl
m = pin.Model()
j1 = m.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "slider")
m.appendBodyToJoint(j1, pin.Inertia.FromBox(1.0, 0.2, 0.12, 0.1), pin.SE3.Identity())
j2 = m.addJoint(j1, pin.JointModelRUBY(), pin.SE3.Identity(), "hinge")
m.appendBodyToJoint(j2, pin.Inertia(0.1, np.array([0, 0, 0.5]), 1e-4 * np.eye(3)), pin.SE3.Identity())
state = crocoddyl.StateMultibody(m)
act = crocoddyl.ActuationModelFull(state)
dam = crocoddyl.DifferentialActionModelFreeFwdDynamics(state, act, crocoddyl.CostModelSum(state, act.nu))
dd, d = dam.createData(), m.createData()
rng = np.random.default_rng(0)
err = 0.0
for _ in range(200):
    q = pin.integrate(m, pin.neutral(m), rng.uniform(-3, 3, m.nv))
    v, u = rng.uniform(-5, 5, m.nv), rng.uniform(-20, 20, m.nv)
    dam.calc(dd, np.concatenate([q, v]), u)
    err = max(err, float(np.abs(dd.xout - pin.aba(m, d, q, v, u)).max()))
print(f"crocoddyl {crocoddyl.__version__} / pinocchio {pin.__version__}: max |a_croc - aba| = {err:.3g}")
if err > 1e-10:
    raise SystemExit("Crocoddyl dynamics disagree with pin.aba: wrong binary pairing")
PY
