"""PlatRock terrains of a slope ending at a rockfall protection embankment whose uphill face
rebounds through rockbounce: a 2-D profile (CSV) and a 3-D terrain (Esri ASCII grid, GeoJSON).

The geometry, along x (downhill): a slope of ``slope_angle`` down to z = 0, a flat toe of
``toe_length``, the embankment's uphill face rising at ``face_angle`` to ``height``, its crest
(``crest_width``), its downhill face at the same angle, and flat ground beyond.  Every element
but the uphill face uses PlatRock's Classical model with ``SOIL``; the uphill face uses the
bounce model registered under ``bounce_model_number`` (``rockbounce.api.platrock.register``).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass

from ..space import EMBANKMENT, KEPT_PROPERTIES

# PlatRock's Classical soil on the slope and around the embankment (its parameters for every model).
SOIL = {"R_n": 0.6, "R_t": 0.95, "roughness": 0.02, "mu_r": 0.3, "v_half": 10.0, "phi": 30.0}


@dataclass(frozen=True)
class Embankment:
    """The terrain's geometry (m, degree): see the module."""

    slope_angle: float = 35.0
    slope_height: float = 40.0
    toe_length: float = 4.0
    face_angle: float = 60.0
    height: float = 5.0
    crest_width: float = 2.0
    beyond: float = 20.0

    @property
    def points(self) -> list[tuple[float, float]]:
        """The profile's (x, z) points, downhill."""
        run = self.height / math.tan(math.radians(self.face_angle))
        x = [0.0]
        x.append(x[-1] + self.slope_height / math.tan(math.radians(self.slope_angle)))
        x.append(x[-1] + self.toe_length)  # the toe: the uphill face starts here
        x.append(x[-1] + run)
        x.append(x[-1] + self.crest_width)
        x.append(x[-1] + run)
        x.append(x[-1] + self.beyond)
        z = [self.slope_height, 0.0, 0.0, self.height, self.height, 0.0, 0.0]
        return list(zip(x, z))

    @property
    def face(self) -> tuple[float, float]:
        """x at the foot and at the top of the uphill face."""
        return self.points[2][0], self.points[3][0]

    @property
    def crest_end(self) -> float:
        """x of the crest's downhill edge: a block beyond it has passed the embankment."""
        return self.points[4][0]

    def z(self, x: float) -> float:
        """Terrain height at ``x`` (linear between the profile's points; flat beyond them)."""
        points = self.points
        if x <= points[0][0]:
            return points[0][1]
        for (x0, z0), (x1, z1) in zip(points, points[1:]):
            if x <= x1:
                return z0 + (z1 - z0) * (x - x0) / (x1 - x0)
        return points[-1][1]


def _face_soil(soil: dict, face_soil: dict | None) -> dict:
    unknown = sorted(set(face_soil or {}) - set(soil))
    if unknown:
        raise ValueError(f"face_soil: {unknown[0]!r} is not a soil parameter: allowed names among {sorted(soil)}")
    return {**soil, **(face_soil or {})}


def _facing(facing: Mapping | None) -> dict[str, float]:
    """The embankment's properties of the uphill face (``space.KEPT_PROPERTIES``), the thesis'
    values where not given: every element carries them (PlatRock reads a column or a soil
    property for every element), and only the face's bounce model reads them."""
    unknown = sorted(set(facing or {}) - set(KEPT_PROPERTIES))
    if unknown:
        raise ValueError(f"facing: {unknown[0]!r} is not an embankment property: allowed names {list(KEPT_PROPERTIES)}")
    return {name: float((facing or {}).get(name, EMBANKMENT[name].default)) for name in KEPT_PROPERTIES}


def write_profile(
    path: str | os.PathLike,
    embankment: Embankment = Embankment(),
    bounce_model_number: int = 3,
    draw: int = 1,
    soil: dict = SOIL,
    face_soil: dict | None = None,
    facing: Mapping | None = None,
) -> str:
    """Write the 2-D profile as PlatRock's terrain CSV (``platrock.TwoD.Objects.Terrain(path)``).

    Each line holds a point and the parameters of the segment that starts there; ``draw`` is the
    uphill face's ``rockbounce_draw`` (1: drawn rebounds, 0: medians), ``face_soil`` what differs
    from ``soil`` on it (e.g. the fitted R_n and R_t of a Classical face), ``facing`` the
    embankment's properties of the face (``facing_friction`` [degree], ``facing_young`` [MPa],
    ``support_tension_modulus`` [MPa]; the thesis' values where not given), which a model of the
    embankment domain answers for.  Returns the path."""
    face = _face_soil(soil, face_soil)
    properties = _facing(facing)
    columns = ["X", "Z", "bounce_model_number", *soil, "rockbounce_draw", *properties]
    lines = [" ".join(columns)]
    for index, (x, z) in enumerate(embankment.points):
        number, parameters = (bounce_model_number, face) if index == 2 else (0, soil)
        values = [x, z, number, *(parameters[k] for k in soil), draw, *properties.values()]
        lines.append(" ".join(str(value) for value in values))
    with open(path, "w") as file:
        file.write("\n".join(lines) + "\n")
    return os.fspath(path)


def _strip(x0: float, x1: float, y0: float, y1: float) -> dict:
    return {"type": "Polygon", "coordinates": [[[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]]}


def write_terrain_3d(
    directory: str | os.PathLike,
    embankment: Embankment = Embankment(),
    width: float = 20.0,
    cell: float = 1.0,
    bounce_model_number: int = 3,
    draw: int = 1,
    soil: dict = SOIL,
    face_soil: dict | None = None,
    facing: Mapping | None = None,
    rocks: int = 10,
    volumes: tuple[float, float] = (0.1, 3.0),
    drop_height: float = 3.0,
    density: float = 2650.0,
) -> dict[str, str]:
    """Write the 3-D terrain: the profile extruded over ``width`` along y on a grid of ``cell``,
    its soil polygons (``face_soil`` and ``facing`` as in ``write_profile``), and a start zone of ``rocks`` blocks
    near the top of the slope.

    Returns the paths: ``dem`` (``DEM_asc``), ``soil`` (``soil_params_geojson``) and ``rocks``
    (``rocks_start_params_geojson``)."""
    os.makedirs(directory, exist_ok=True)
    paths = {
        name: os.path.join(os.fspath(directory), f"{name}.{suffix}")
        for name, suffix in (("dem", "asc"), ("soil", "geojson"), ("rocks", "geojson"))
    }
    length = embankment.points[-1][0]
    nx, ny = int(round(length / cell)) + 1, int(round(width / cell)) + 1
    row = " ".join(f"{embankment.z(i * cell):.6f}" for i in range(nx))
    with open(paths["dem"], "w") as file:
        file.write(f"ncols {nx}\nnrows {ny}\nxllcorner 0\nyllcorner 0\ncellsize {cell}\nNODATA_value -9999\n")
        file.write("\n".join([row] * ny) + "\n")
    foot, top = embankment.face
    face = _face_soil(soil, face_soil)
    properties = _facing(facing)
    features = [(0.0 - cell, foot, 0, soil), (foot, top, bounce_model_number, face), (top, length + cell, 0, soil)]
    soil_features = [
        {
            "type": "Feature",
            "geometry": _strip(x0, x1, -cell, width + cell),
            "properties": {"bounce_model_number": number, **parameters, "rockbounce_draw": draw, **properties},
        }
        for x0, x1, number, parameters in features
    ]
    with open(paths["soil"], "w") as file:
        json.dump({"type": "FeatureCollection", "features": soil_features}, file)
    slope_run = embankment.points[1][0]  # the start zone: 10-25 % of the way down the slope, mid-width
    start = {
        "type": "Feature",
        "geometry": _strip(0.1 * slope_run, 0.25 * slope_run, 0.25 * width, 0.75 * width),
        "properties": {
            "number": rocks,
            "z": drop_height,
            "rocks_min_vol": volumes[0],
            "rocks_max_vol": volumes[1],
            "density": density,
            "vz": -2.0,
        },
    }
    with open(paths["rocks"], "w") as file:
        json.dump({"type": "FeatureCollection", "features": [start]}, file)
    return paths
