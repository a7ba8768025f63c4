"""Host side of one YADE impact: validate, launch ``yade -n -x scene.py``, parse.

YADE runs on Debian's system Python; rockbounce never imports it. Each run gets a
private working directory (also its HOME and TMPDIR) so that concurrent runs share
no file, and JSON goes in and out through that directory.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import rockbounce
from rockbounce.runner.fidelity import DEFAULT_LEVEL, level_settings, scene_settings
from rockbounce.runner.worker import thread_worker
from rockbounce.space import (
    DEFAULT_DENSITY,
    OUTPUTS,
    STATUSES,
    SUPPORT_LAWS,
    ParameterError,
    validate_embankment,
    validate_impact,
)

SCENE = Path(__file__).with_name("scene.py")
# Each embankment property (``space.EMBANKMENT``) as the scene's material parameters it sets:
# (element, parameter, factor from the property's unit to the scene's SI units and radians).
# YADE gives a contact the smaller friction angle of its two materials, so the block-facing
# friction is set on the block and on every facing element it can touch.
_DEGREE = math.pi / 180.0
EMBANKMENT_MATERIALS = {
    "facing_friction": [(element, "frictionAngle", _DEGREE) for element in ("block", "pfacet", "connection", "node")],
    "facing_young": [("pfacet", "young", 1e6)],
    "support_tension_modulus": [("support", "tensionModulus", 1e6)],
    "support_compression_modulus": [("support", "compressionModulus", 1e6)],
    "support_compression_strength": [("support", "sigmaCompression", 1e6)],
    "membrane_density": [("node", "density", 1.0)],
}
MATERIAL_ELEMENTS = ("node", "connection", "pfacet", "block", "support")
STDERR_TAIL = 4000  # characters of YADE's stderr kept on failure
# A coefficient whose incident component is below this fraction of |v_in| is undefined.
TANGENTIAL_EPSILON = 1e-6


class YadeNotFoundError(RuntimeError):
    """The yade executable is missing."""


@dataclass
class ImpactResult:
    """One impact's inputs, outputs (``rockbounce.space.OUTPUTS``), status and provenance."""

    inputs: dict
    status: str
    message: str = ""
    outputs: dict = field(default_factory=dict)
    provenance: dict = field(default_factory=dict)
    stderr_tail: str = ""
    diagnostics: dict = field(default_factory=dict)

    def __getattr__(self, name):
        outputs = self.__dict__.get("outputs", {})
        if name in outputs:
            return outputs[name]
        raise AttributeError(name)

    def to_dict(self) -> dict:
        """Flat JSON-able dict: inputs, every output (NaN when absent), status, provenance."""
        flat = dict(self.inputs)
        flat.update({name: self.outputs.get(name, math.nan) for name in OUTPUTS})
        flat.update(status=self.status, message=self.message, stderr_tail=self.stderr_tail)
        flat.update(self.provenance)
        return flat


def restitution(raw: dict) -> dict:
    """Restitution coefficients from the face-frame velocities of a run.

    Rn = |vn_out / vn_in|; Rt = vt_out / vt_in, NaN when |vt_in| < 1e-6 |v_in|
    (normal incidence), so the NaN-free ratios vt_out/|v_in| and vn_out/|v_in| are
    always given; RTE = total kinetic energy out / in (rotation included);
    R_omega = omega_out / omega_in, NaN when omega_in = 0.
    """
    speed = math.hypot(raw["vn_in"], raw["vt_in"])
    vt_defined = abs(raw["vt_in"]) >= TANGENTIAL_EPSILON * speed
    return {
        "Rn": abs(raw["vn_out"] / raw["vn_in"]),
        "Rt": raw["vt_out"] / raw["vt_in"] if vt_defined else math.nan,
        "vn_out_ratio": raw["vn_out"] / speed,
        "vt_out_ratio": raw["vt_out"] / speed,
        "RTE": raw["energy_out"] / raw["energy_in"],
        "R_omega": raw["omega_out"] / raw["omega_in"] if raw["omega_in"] != 0 else math.nan,
    }


# Scene outputs kept as diagnostics (not campaign variables).
DIAGNOSTICS = (
    "dt_estimate",
    "membrane_cells",
    "membrane_mass",
    "energy_terms",
    "mass",
    "force_peak_instant",
    "supports_broken",
)


def _check_curve(points, support) -> None:
    """The elastic supports' stress-strain curve: >= 2 (strain, stress [Pa]) points, finite,
    >= 0, strain increasing; a wire strained past the last point breaks."""
    allowed = "for support='elastic', a list of >= 2 (strain, stress) pairs, finite, >= 0, strain increasing"
    field = "materials.support.strainStressValues"
    if support != "elastic":
        raise ParameterError(field, points, allowed)
    try:
        pairs = [(float(strain), float(stress)) for strain, stress in points]
    except (TypeError, ValueError):
        raise ParameterError(field, points, allowed) from None
    if (
        len(pairs) < 2
        or not all(math.isfinite(x) and x >= 0 for pair in pairs for x in pair)
        or any(b[0] <= a[0] for a, b in zip(pairs, pairs[1:]))
    ):
        raise ParameterError(field, points, allowed)


def check_request(
    radius, velocity, angle, omega, density, support, pfacets, materials, dt_factor, timeout, threads
) -> dict:
    """Validate everything before launch; returns the impact as floats."""
    impact = validate_impact(dict(radius=radius, velocity=velocity, angle=angle, omega=omega, density=density))
    if support not in SUPPORT_LAWS:
        raise ParameterError("support", support, f"one of {list(SUPPORT_LAWS)}")
    if not isinstance(pfacets, bool):
        raise ParameterError("pfacets", pfacets, "true or false")
    for element, values in (materials or {}).items():
        if element not in MATERIAL_ELEMENTS:
            raise ParameterError("materials", element, f"elements {list(MATERIAL_ELEMENTS)}")
        for key, value in values.items():
            if (element, key) == ("support", "strainStressValues"):
                _check_curve(value, support)
            elif not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ParameterError(f"materials.{element}.{key}", value, "a finite number >= 0")
    if not (isinstance(dt_factor, (int, float)) and math.isfinite(dt_factor) and dt_factor > 0):
        raise ParameterError("dt_factor", dt_factor, "a finite number > 0")
    if timeout is not None and not (isinstance(timeout, (int, float)) and timeout > 0):
        raise ParameterError("timeout", timeout, "None or a number of seconds > 0")
    if not (isinstance(threads, int) and not isinstance(threads, bool) and threads >= 1):
        raise ParameterError("threads", threads, "an integer >= 1")
    return impact


def yade_executable() -> str:
    path = shutil.which(os.environ.get("ROCKBOUNCE_YADE", "yade"))
    if path is None:
        raise YadeNotFoundError(
            "the yade executable was not found: `make setup` installs it "
            "(Debian: apt-get install -y yade), or set ROCKBOUNCE_YADE"
        )
    return path


def embankment_materials(embankment: dict) -> dict:
    """The scene's material overrides that set the embankment properties ``embankment`` (every
    property of ``space.EMBANKMENT``, as ``validate_embankment`` returns them)."""
    materials: dict = {}
    for name, value in embankment.items():
        for element, parameter, factor in EMBANKMENT_MATERIALS[name]:
            materials.setdefault(element, {})[parameter] = value * factor
    return materials


def simulate(
    radius: float,
    velocity: float,
    angle: float,
    omega: float = 0.0,
    *,
    density: float = DEFAULT_DENSITY,
    support: str = "elastoplastic",
    pfacets: bool = True,
    fidelity: str = DEFAULT_LEVEL,
    fidelity_overrides: dict | None = None,
    dt_factor: float = 1.0,
    embankment: dict | None = None,
    materials: dict | None = None,
    timeout: float | None = 600.0,
    threads: int = 1,
    max_steps: int | None = None,
    reuse_process: bool = False,
) -> ImpactResult:
    """Run one block impact in YADE and return its result.

    radius [m], velocity |v_in| [m/s], angle [deg] between trajectory and face (90 =
    normal), omega [rad/s] (> 0 rolls toward +t), density [kg/m3]. ``fidelity`` names
    a level of ``rockbounce.runner.fidelity.LEVELS``; ``dt_factor`` scales its time
    step; ``timeout`` [s] is the wall-clock limit of the YADE process; ``threads`` the
    OpenMP threads inside YADE. ``embankment``: properties of ``space.EMBANKMENT`` (name ->
    value in its units; the others keep the thesis' values), recorded with the inputs; they set
    the scene's materials and may not be combined with ``materials`` (raw scene parameters, for
    the benchmarks). ``reuse_process``: run in this thread's persistent YADE process
    (``rockbounce.runner.worker``; same answer, no start-up) instead of a new one. Bad input raises
    ParameterError before anything runs; every failure after launch is a status (see
    ``rockbounce.space.STATUSES``).
    """
    impact = check_request(
        radius, velocity, angle, omega, density, support, pfacets, materials, dt_factor, timeout, threads
    )
    properties = None
    if embankment is not None:
        if materials:
            raise ParameterError("materials", materials, "nothing when embankment properties are given")
        properties = validate_embankment(embankment, support)
        materials = embankment_materials({name: properties[name] for name in embankment})
    settings = level_settings(fidelity, **(fidelity_overrides or {}))
    spec = {
        "impact": impact,
        "support": support,
        "pfacets": pfacets,
        "materials": materials or {},
        "fidelity": {
            "name": fidelity,
            "settings": scene_settings(settings, impact["radius"], impact["velocity"], impact["angle"]),
        },
        "dt_factor": float(dt_factor),
    }
    if timeout is not None:
        spec["wall_limit"] = 0.9 * timeout  # the scene stops itself cleanly first
    if max_steps is not None:
        spec["max_steps"] = int(max_steps)
    inputs = dict(impact, support=support, pfacets=pfacets, dt_factor=float(dt_factor), **(properties or {}))
    provenance = {
        "fidelity": json.dumps({"name": fidelity, "settings": settings}, sort_keys=True),
        "rockbounce_version": rockbounce.__version__,
        "host": socket.gethostname(),
        "start_time": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    if not isinstance(reuse_process, bool):
        raise ParameterError("reuse_process", reuse_process, "true or false")
    if reuse_process:
        raw, stderr, elapsed = thread_worker(yade_executable(), SCENE, threads).run(spec, timeout)
    else:
        raw, stderr, elapsed = _launch(spec, timeout, threads)
    provenance["yade_version"] = raw.get("yade_version", "")
    status = raw.get("status", "crashed")
    if status not in STATUSES:
        status, raw["message"] = "crashed", f"unknown status {status!r} from scene.py"
    outputs = {name: float(raw[name]) for name in OUTPUTS if name in raw and raw[name] is not None}
    outputs["wall_time"] = elapsed
    if status == "ok":
        outputs.update(restitution(raw))
    result = ImpactResult(
        inputs=inputs, status=status, message=raw.get("message", ""), outputs=outputs, provenance=provenance
    )
    if status != "ok":
        result.stderr_tail = (raw.get("traceback", "") + stderr)[-STDERR_TAIL:]
    result.diagnostics = {k: raw[k] for k in DIAGNOSTICS if k in raw}
    if "wall_time" in raw:
        result.diagnostics["integration_time"] = raw["wall_time"]  # building excluded
    return result


def _launch(spec: dict, timeout: float | None, threads: int) -> tuple[dict, str, float]:
    """Run scene.py in a private directory; returns (raw result, stderr, wall time [s])."""
    executable = yade_executable()
    with tempfile.TemporaryDirectory(prefix="rockbounce-") as workdir:
        work = Path(workdir)
        (work / "input.json").write_text(json.dumps(spec))
        env = dict(os.environ, HOME=workdir, TMPDIR=workdir, OMP_NUM_THREADS=str(threads))
        env.pop("DISPLAY", None)
        command = [executable, "-n", "-x", "-j", str(threads), str(SCENE), "input.json", "output.json"]
        started = time.monotonic()
        process = subprocess.Popen(
            command,
            cwd=workdir,
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        hard_limit = None if timeout is None else timeout + 30.0  # scene start-up and tear-down
        try:
            stdout, stderr = process.communicate(timeout=hard_limit)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            stdout, stderr = process.communicate()
            elapsed = time.monotonic() - started
            return (
                {"status": "timeout", "message": f"killed after {elapsed:.1f} s (limit {timeout} s)"},
                stdout + stderr,
                elapsed,
            )
        elapsed = time.monotonic() - started
        output = work / "output.json"
        if not output.exists():
            return (
                {"status": "crashed", "message": f"yade exited with code {process.returncode} and wrote no result"},
                stdout + stderr,
                elapsed,
            )
        return json.loads(output.read_text()), stdout + stderr, elapsed
