"""One physical outgoing state per query: the restitution coefficients made consistent by construction.

Rn, vt_out/|v_in|, omega_out and RTE are separate GPs, so their medians alone can describe a
block leaving with more energy than it came with, or with an energy that is not the predicted
RTE.  In the face frame, with everything relative to the incident speed |v| (s = omega R / |v|):

    e_in  = 1 + 2/5 s_in^2,    e_out = (Rn sin(angle))^2 + (vt_out/|v|)^2 + 2/5 (omega_out R / |v|)^2

(a sphere, I = 2/5 m R^2), and RTE = e_out / e_in.  The consistent state is the components' GPs
with their energy kept inside the RTE GP's own central ``ENERGY_BOUND_LEVEL`` interval (whose top
is always below 1): where the components carry more energy than its top, or less than its
bottom, all three are multiplied by the one factor k that brings their energy to that edge;
elsewhere k = 1.  The returned RTE is the state's own energy: consistent by construction, never
more than the incoming energy, and always inside RTE's interval, which stays its GP's.
``benchmarks/consistency.py`` (``consistency.json``) compares this with the RTE GP's median as
the energy of every state (which moved the tangential coefficient further from the held-out
runs) and with a cap at the incoming energy (which leaves RTE = 1, a rebound without loss,
where the GPs overshoot).
"""

from __future__ import annotations

import numpy as np

from ..space import INPUT_NAMES

COMPONENTS = ("Rn", "vt_out_ratio", "omega_out")
RADIUS, VELOCITY, ANGLE, OMEGA = (INPUT_NAMES.index(name) for name in ("radius", "velocity", "angle", "omega"))
INERTIA = 0.4  # I / (m R^2) of a sphere


def incoming_energy(x: np.ndarray) -> np.ndarray:
    """e_in: the incident kinetic energy over (m |v|^2 / 2), rotation included, at inputs ``x`` (n, 4)."""
    spin = x[:, OMEGA] * x[:, RADIUS] / x[:, VELOCITY]
    return 1.0 + INERTIA * spin**2


def component_energy(x: np.ndarray, rn, vt_ratio, omega_out) -> np.ndarray:
    """e_out of the components (n,) (see the module), at inputs ``x`` (n, 4)."""
    normal = rn * np.sin(np.radians(x[:, ANGLE]))
    spin = omega_out * x[:, RADIUS] / x[:, VELOCITY]
    return normal**2 + vt_ratio**2 + INERTIA * spin**2


ENERGY_BOUND_LEVEL = 0.95


def bounded_state(x: np.ndarray, rn, vt_ratio, omega_out, rte_low, rte_high) -> tuple[np.ndarray, np.ndarray]:
    """(k, RTE of the state): the one factor of the three components that brings their energy
    ratio into [``rte_low``, ``rte_high``] (1 where it is inside), and that energy ratio."""
    ratio = component_energy(x, rn, vt_ratio, omega_out) / incoming_energy(x)
    energy = np.minimum(np.maximum(ratio, rte_low), rte_high)
    # energy / ratio is exactly 1 where the state is inside; a state without energy is left as it is
    return np.sqrt(energy / np.where(ratio > 0.0, ratio, energy)), energy
