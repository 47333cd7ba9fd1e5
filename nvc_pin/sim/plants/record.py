"""A plant's record (:meth:`~nvc_pin.sim.result.SimulationResult.plant_record`) in words."""

from __future__ import annotations


def format_plant(record: dict) -> str:
    """One line naming the plant of a run's ``plant`` record (:meth:`~nvc_pin.SimulationResult.plant_record`)."""
    if record.get("controller_model"):
        text = f"the controller's own model ({record.get('scheme')}, one step per period)"
    elif record.get("plant") == "mujoco":
        text = (f"MuJoCo {record['mujoco']} ({record['integrator']}, {record['nstep']} steps of "
                f"{record['timestep'] * 1e3:g} ms per period)")
    else:
        text = (f"Pinocchio's model by {str(record.get('scheme')).upper()}, {record.get('substeps')} steps of "
                f"{record.get('dt', 0.0) * 1e3:g} ms per period")
    extras = []
    if record.get("torque_rate"):
        extras.append(f"torques at {record['torque_rate']:g} Hz ({record.get('torque_samples')} per period, the "
                      "controller's law between updates)")
    if record.get("scale_mass"):
        extras.append("mass x " + ", ".join(f"{k} {v:g}" for k, v in record["scale_mass"].items()))
    if record.get("damping"):
        extras.append("damping " + ", ".join(f"{k} {v}" for k, v in record["damping"].items()))
    if record.get("noise") is not None:
        extras.append(f"noise sigma {record['noise']} (seed {record['noise_seed']})")
    if record.get("delay"):
        extras.append(f"delay {record['delay']} period{'s' if record['delay'] > 1 else ''}")
    return text + ("; " + "; ".join(extras) if extras else "")
