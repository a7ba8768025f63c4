"""Rebound models the surrogate is scored against, fitted on the same training runs.

Every model here, like ``Surrogate``, is built from training runs ``(X_train, Y_train)`` and
answers ``predict(X) -> {output: (mean, std)}`` (std NaN where the model has none), the
interface ``validation.cross_validate`` and the benchmarks use:

* ``ConstantBaseline``: the training mean of each output, as the constant restitution
  coefficients of Rockyfor3D or PlatRock's "Classical" model; its std is the training
  standard deviation.
* ``NearestNeighbourBaseline``: the output of the nearest training impact in the [0, 1]-scaled
  input space (``scipy.spatial.cKDTree``; the mean of its runs where it was replicated), as
  PlatRock's Toe_Tree_2022 table look-up; no std.
* ``BourrierBaseline``: PlatRock's Bourrier model (``bourrier_rebound``) with its three
  parameters fitted by least squares; no std.
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np
from scipy.spatial import cKDTree

from .process import replicate_groups
from ..space import INPUT_NAMES
from .scaling import domain_bounds

# PlatRock's allowed ranges of the Bourrier parameters (``Bourrier.valid_input_attrs``):
# R_t [-], v_half [m/s], phi [degree].
BOURRIER_BOUNDS = {"R_t": (0.0, 0.95), "v_half": (0.0, 50.0), "phi": (0.0, 40.0)}
BOURRIER_OUTPUTS = ("Rn", "vt_out_ratio", "RTE")


class ConstantBaseline:
    """The training mean of each output everywhere; std = the training standard deviation."""

    def __init__(self, X_train, Y_train: Mapping[str, np.ndarray]):
        self.means, self.stds = {}, {}
        for name, y in Y_train.items():
            y = np.asarray(y, dtype=np.float64)
            y = y[np.isfinite(y)]
            self.means[name] = float(np.mean(y))
            self.stds[name] = float(np.std(y, ddof=1)) if len(y) > 1 else float("nan")

    def predict(self, X) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        n = len(np.atleast_2d(X))
        return {name: (np.full(n, self.means[name]), np.full(n, self.stds[name])) for name in self.means}


class NearestNeighbourBaseline:
    """The output of the nearest training impact (in the inputs scaled to [0, 1] over the campaign
    domain of ``input_names``), the mean of its runs where it was run more than once; std NaN."""

    def __init__(self, X_train, Y_train: Mapping[str, np.ndarray], input_names=INPUT_NAMES):
        self._low, self._high = domain_bounds(input_names)
        x01 = self._scale(X_train)
        self._trees, self._values = {}, {}
        for name, y in Y_train.items():
            y = np.asarray(y, dtype=np.float64)
            keep = np.isfinite(y)
            first, group = replicate_groups(x01[keep])
            self._trees[name] = cKDTree(x01[keep][first])
            self._values[name] = np.bincount(group, y[keep]) / np.bincount(group)

    def _scale(self, X) -> np.ndarray:
        return (np.atleast_2d(np.asarray(X, dtype=np.float64)) - self._low) / (self._high - self._low)

    def predict(self, X) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        x01 = self._scale(X)
        result = {}
        for name, tree in self._trees.items():
            _, nearest = tree.query(x01)
            result[name] = (self._values[name][nearest], np.full(len(x01), np.nan))
        return result


def bourrier_rebound(radius, velocity, angle, omega, R_t: float, v_half: float, phi: float) -> dict[str, np.ndarray]:
    """PlatRock's ``Bourrier`` bounce model in rockbounce's face frame, vectorised.

    Source: PlatRock (Irstea/INRAE: F. Kneib, F. Bourrier, D. Toe et al., GPL-3,
    PyPI ``platrock``), ``platrock/Common/BounceModels.py``, class ``Bourrier``
    ("see [Bourrier2011]"), re-implemented from its formulas.  A lumped-mass sphere
    (I = 2/5 m r^2) with, for vn = |v| sin(angle), vt = |v| cos(angle), s = |omega|:

    * Rn = v_half / (vn + v_half)  (normal restitution decreasing with speed);
    * tan(psi) = 2 R_t (vt + r s) / (7 vn (1 + Rn)); if psi < phi the contact
      sticks ("adhesion"): vt_out = R_t (5 vt - 2 r s) / 7 and the block leaves
      rolling, omega_out = vt_out / r;
    * otherwise it slides: vt_out = R_t vt + tan(phi) (1 + Rn) vn and the spin
      about (vt x n) becomes R_t s - 5/2 (1 + Rn) vn / r.

    Two features of PlatRock's implementation are kept as they are although a
    Coulomb rigid-body impact would differ: the incident spin enters as its
    magnitude |omega| (PlatRock treats every spin as adding to the slip), and in
    the sliding branch the friction term is added to the tangential speed and
    the spin change carries no tan(phi).  PlatRock's random roughness rotation of
    the normal is not applied (smooth face).

    radius [m], velocity |v_in| [m/s], angle [degree] between trajectory and face,
    omega [rad/s] (arrays broadcast); R_t [-], v_half [m/s], phi [degree].
    Returns ``Rn``, ``vt_out_ratio`` = vt_out / |v_in|, ``omega_out`` [rad/s]
    (rockbounce's sign: > 0 rolls toward +t), ``RTE`` (rotation included) and
    ``adhesion`` (bool).
    """
    radius, velocity, angle, omega = np.broadcast_arrays(
        *(np.asarray(a, dtype=np.float64) for a in (radius, velocity, angle, omega))
    )
    vn = velocity * np.sin(np.radians(angle))
    vt = velocity * np.cos(np.radians(angle))
    spin = np.abs(omega)
    rn = v_half / (vn + v_half)
    adhesion = 2.0 * R_t * (vt + radius * spin) < 7.0 * vn * (1.0 + rn) * math.tan(math.radians(phi))
    vt_stick = R_t * (5.0 * vt - 2.0 * radius * spin) / 7.0
    vt_slide = R_t * vt + math.tan(math.radians(phi)) * (1.0 + rn) * vn
    vt_out = np.where(adhesion, vt_stick, vt_slide)
    # PlatRock's spin is about (vt x n) = -(n x t): rockbounce's omega is its negative.
    omega_out = np.where(adhesion, vt_stick / radius, 2.5 * (1.0 + rn) * vn / radius - R_t * spin)
    inertia = 0.4 * radius**2  # I / m
    rte = ((rn * vn) ** 2 + vt_out**2 + inertia * omega_out**2) / (velocity**2 + inertia * omega**2)
    return {"Rn": rn, "vt_out_ratio": vt_out / velocity, "omega_out": omega_out, "RTE": rte, "adhesion": adhesion}


class BourrierBaseline:
    """PlatRock's Bourrier model with (R_t, v_half, phi) fitted by least squares on training runs.

    The residuals are those of ``BOURRIER_OUTPUTS`` (Rn, vt_out_ratio, RTE, all
    dimensionless, equally weighted; NaN values dropped), within PlatRock's
    ranges ``BOURRIER_BOUNDS``.  phi only switches between adhesion and sliding
    where least squares has no gradient, so it is searched on a 1° grid with
    (R_t, v_half) fitted at each value.  ``predict`` has the interface of the
    validation baselines (std NaN).  Attributes: ``parameters`` (R_t [-],
    v_half [m/s], phi [degree]), ``adhesion_fraction`` of the training runs.
    """

    def __init__(self, X_train, Y_train: Mapping[str, np.ndarray]):
        from scipy.optimize import least_squares

        X = np.asarray(X_train, dtype=np.float64)
        targets = {name: np.asarray(Y_train[name], dtype=np.float64) for name in BOURRIER_OUTPUTS if name in Y_train}
        targets = {name: y for name, y in targets.items() if np.isfinite(y).any()}
        if not targets:
            raise ValueError(f"no training values of {BOURRIER_OUTPUTS} to fit the Bourrier model to")
        keep = {name: np.isfinite(y) for name, y in targets.items()}

        def residuals(p, phi):
            out = bourrier_rebound(*X.T, p[0], p[1], phi)
            return np.concatenate([(out[name] - y)[keep[name]] for name, y in targets.items()])

        low = [BOURRIER_BOUNDS["R_t"][0], 1e-6]  # v_half > 0: Rn = 0 is no model
        high = [BOURRIER_BOUNDS["R_t"][1], BOURRIER_BOUNDS["v_half"][1]]
        best = None
        phi_low, phi_high = BOURRIER_BOUNDS["phi"]
        for phi in np.linspace(phi_low, phi_high, int(phi_high - phi_low) + 1):
            result = least_squares(residuals, x0=[0.5, 10.0], bounds=(low, high), args=(phi,))
            if best is None or result.cost < best[0]:
                best = (result.cost, result.x, float(phi))
        _, (r_t, v_half), phi = best
        self.parameters = {"R_t": float(r_t), "v_half": float(v_half), "phi": phi}
        self.adhesion_fraction = float(np.mean(bourrier_rebound(*X.T, **self.parameters)["adhesion"]))

    def predict(self, X) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        out = bourrier_rebound(*X.T, **self.parameters)
        return {name: (out[name], np.full(len(X), np.nan)) for name in BOURRIER_OUTPUTS}
