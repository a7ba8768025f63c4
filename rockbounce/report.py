"""The benchmark report: PNG figures and one Markdown page (``rockbounce report``).

``build_report`` reads the JSON the scripts of ``benchmarks/`` write into their
``results`` directory, the shipped campaign runs (``data_dir``) and a surrogate,
and writes into ``out_dir``:

* ``cost_vs_error.png``: cost per rebound against held-out error of every rebound
  model (YADE fidelity levels, the GP, 1-NN look-up, constant coefficients and
  PlatRock's Bourrier model fitted, ``surrogate.baselines.BourrierBaseline``);
* ``learning_curve.png``: the GP's held-out error against training runs and CPU-hours;
* ``fidelity_ladder.png``: YADE wall time per impact against the error to the reference;
* ``stability.png``: the dt stability map, PFacet symmetry, GP conditioning;
* ``response_surfaces.png``: Rn, Rt, RTE sweeps, surrogate bands and direct YADE points;
* ``index.md``: the page, with the tables, thesis Table 6, and the machine and date
  of every timing.

A missing benchmark JSON never stops the report: its figure is still written with
a "not yet measured: run benchmarks/NAME.py" message on it, and the page says so.
Paths are relative to the current directory (run it from the repository root).
"""

from __future__ import annotations

import json
import math
import os
import platform
import shutil
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable, Iterable, Mapping

import numpy as np

import rockbounce

from .space import DOMAIN, INPUT_NAMES
from .surrogate.baselines import BourrierBaseline

BENCHMARKS = (
    "fidelity_ladder",
    "stability_map",
    "thesis_table6",
    "surrogate_fit",
    "query_speed",
    "campaign_scaling",
    "response_points",
)
FIGURES = {
    "cost_vs_error": "Rebound models: cost against error",
    "learning_curve": "Learning curve of the GP surrogate",
    "fidelity_ladder": "Fidelity ladder of the YADE scene",
    "stability": "Stability: time step, PFacet symmetry, GP conditioning",
    "response_surfaces": "Response surfaces: surrogate against direct YADE runs",
}
ERROR_OUTPUTS = ("Rn", "RTE")  # the error of a model is the worst of their RMSEs
ERROR_OUTPUTS_WITH_RT = ("Rn", "Rt", "RTE")  # the coefficients the fidelity ladder compares
SCORED_OUTPUTS = ("Rn", "vt_out_ratio", "RTE")
RESPONSE_RADII = (0.3, 1.0)  # m
RT_MAX_ANGLE = 80.0  # degree: Rt = vt_out / vt_in is drawn below this only (vt_in -> 0 at 90)
CURVE_POINTS = 121
TIMING_QUERIES = 100_000
STATUS_COLOURS = {
    "ok": "tab:green",
    "unstable": "tab:red",
    "not_separated": "tab:orange",
    "no_contact": "tab:grey",
    "timeout": "tab:purple",
    "crashed": "black",
}


def _unit(name: str) -> str:
    """`` unit`` of an input as printed after a number (``°`` for the angle)."""
    return "°" if name == "angle" else f" {DOMAIN[name].units}"


def hint(name: str) -> str:
    """The message that replaces the results of benchmark ``name`` until its JSON exists."""
    return f"not yet measured: run benchmarks/{name}.py"


@dataclass(frozen=True)
class Sweep:
    """A response-surface sweep: ``variable`` over ``points`` with the other inputs ``fixed``.

    Units of ``rockbounce.space.DOMAIN`` (m, m/s, degree, rad/s); the radius is
    given per curve.  ``benchmarks/response_points.py`` runs YADE at ``points``.
    """

    key: str
    variable: str
    points: tuple[float, ...]
    fixed: tuple[tuple[str, float], ...]

    @property
    def normal_incidence(self) -> bool:
        return dict(self.fixed).get("angle") == 90.0

    def describe(self) -> str:
        """The fixed inputs, e.g. ``velocity 12 m/s, omega 0 rad/s``."""
        return ", ".join(f"{name} {value:g}{_unit(name)}" for name, value in self.fixed)

    def inputs(self, radius: float, values) -> np.ndarray:
        """Physical inputs (n, 4) in ``INPUT_NAMES`` order along the sweep at ``values``."""
        values = np.asarray(values, dtype=np.float64)
        columns = dict(self.fixed, radius=radius)
        columns[self.variable] = values
        return np.column_stack(
            [np.broadcast_to(np.asarray(columns[name], dtype=np.float64), values.shape) for name in INPUT_NAMES]
        )


# The thesis' Figs 40-44: against angle at 12 m/s, against velocity at 70°, against spin at 10 and 25 m/s
# (normal impact), each for RESPONSE_RADII.
RESPONSE_SWEEPS = (
    Sweep("angle", "angle", (10.0, 30.0, 50.0, 70.0, 90.0), (("velocity", 12.0), ("omega", 0.0))),
    Sweep("velocity", "velocity", (6.0, 12.0, 18.0, 24.0), (("angle", 70.0), ("omega", 0.0))),
    Sweep("omega_v10", "omega", (-30.0, -15.0, 0.0, 15.0, 30.0), (("velocity", 10.0), ("angle", 90.0))),
    Sweep("omega_v25", "omega", (-30.0, -15.0, 0.0, 15.0, 30.0), (("velocity", 25.0), ("angle", 90.0))),
)


def machine() -> dict:
    """Where and when the report's own timings ran: date (ISO 8601 UTC), host, cpus, processor, python."""
    return {
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "host": socket.gethostname(),
        "cpus": os.cpu_count(),
        "processor": platform.processor() or platform.machine(),
        "python": platform.python_version(),
    }


# -- inputs of the report -----------------------------------------------------------------------


def refresh_benchmarks(results_dir="benchmarks/results", names=BENCHMARKS) -> dict[str, int]:
    """Re-run ``benchmarks/NAME.py`` for each of ``names``; return their exit codes.

    The scripts are looked for in the parent of ``results_dir`` (where they write
    their JSON) and run with ``sys.executable`` from the directory above it (the
    repository root); ``query_speed`` on core 0 when ``taskset`` exists.  The YADE
    benchmarks take hours.
    """
    bench_dir = Path(results_dir).resolve().parent
    codes = {}
    for name in names:
        script = bench_dir / f"{name}.py"
        if not script.is_file():
            raise FileNotFoundError(f"no benchmark script {script} (results_dir must be benchmarks/results)")
        command = [sys.executable, str(script)]
        if name == "query_speed" and shutil.which("taskset"):
            command = ["taskset", "-c", "0", *command]
        print(f"running {' '.join(command)}", flush=True)
        codes[name] = subprocess.run(command, cwd=bench_dir.parent, check=False).returncode
    return codes


def _load_results(results_dir: Path) -> tuple[dict[str, dict], dict[str, str]]:
    """(benchmark -> payload, benchmark -> why it is missing) for every name of ``BENCHMARKS``."""
    payloads, missing = {}, {}
    for name in BENCHMARKS:
        path = results_dir / f"{name}.json"
        if not path.is_file():
            missing[name] = hint(name)
            continue
        try:
            payloads[name] = json.loads(path.read_text())
        except (OSError, ValueError) as error:
            missing[name] = f"{path} is unreadable ({error}): run benchmarks/{name}.py again"
    return payloads, missing


def _campaign(data_dir: Path, stems: Iterable[str]):
    """(X, Y of SCORED_OUTPUTS, paths joined by " + ") of the ok runs of ``data_dir/stem.nc`` (else
    ``.h5``) pooled over the ``stems`` found, or None."""
    from .surrogate.training import read_campaigns

    found = [
        next((path for path in (data_dir / f"{stem}.nc", data_dir / f"{stem}.h5") if path.is_file()), None)
        for stem in stems
    ]
    paths = [path for path in found if path is not None]
    if not paths:
        return None
    x, y, _ = read_campaigns(paths)
    y = {name: y[name] for name in SCORED_OUTPUTS if name in y and np.isfinite(y[name]).any()}
    return (x, y, " + ".join(map(str, paths))) if len(x) and y else None


PROVENANCE_SHOWN = ("campaign", "runs_total", "runs_ok", "fidelity", "yade_versions", "mean_wall_time_ok_s")


def _fidelity_name(fidelity):
    """A fidelity recorded as JSON (name and settings) by its name; anything else as it is."""
    if isinstance(fidelity, str) and fidelity.startswith("{"):
        return json.loads(fidelity).get("name", fidelity)
    return fidelity


def _provenance_summary(provenance: Mapping) -> dict:
    """The PROVENANCE_SHOWN fields, the fidelity by its name (pooled campaigns: their distinct names)."""
    shown = {key: provenance[key] for key in PROVENANCE_SHOWN if key in provenance}
    if isinstance(shown.get("fidelity"), list):
        names = sorted({str(_fidelity_name(fidelity)) for fidelity in shown["fidelity"]})
        shown["fidelity"] = names[0] if len(names) == 1 else names
    elif "fidelity" in shown:
        shown["fidelity"] = _fidelity_name(shown["fidelity"])
    return shown


def _surrogate(model):
    """(Surrogate or None, description) for the ``model`` argument (None: the shipped one if present)."""
    from .api.query import default_model_path, resolve_model
    from .surrogate import Surrogate

    if model is None:
        try:
            return resolve_model(None), "shipped model `rockbounce/data/model.nc`"
        except FileNotFoundError:
            return None, f"no surrogate (none given, none shipped at {default_model_path()})"
    if isinstance(model, Surrogate):
        return model, repr(model)
    return resolve_model(model), str(model)


def _f(value) -> float:
    """A JSON number as a float (null -> NaN)."""
    return math.nan if value is None else float(value)


def _fmt(value, spec: str = ".3g") -> str:
    """A number for a table ("—" for null or NaN)."""
    value = _f(value)
    return format(value, spec) if math.isfinite(value) else "—"


def _table(headers, rows) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines)


def _when(payload: Mapping) -> str:
    m = payload.get("machine", {})
    return f"{m.get('date', '?')} on {m.get('host', '?')} ({m.get('cpus', '?')} CPUs)"


def best_of(function: Callable[[], object], repeats: int = 3) -> float:
    """Shortest wall time [s] of ``repeats`` calls of ``function``."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def domain_queries(n: int, seed: int = 0) -> np.ndarray:
    """``n`` uniform random impacts (n, 4) inside ``DOMAIN``, physical units."""
    low = np.array([DOMAIN[name].low for name in INPUT_NAMES])
    high = np.array([DOMAIN[name].high for name in INPUT_NAMES])
    return low + (high - low) * np.random.default_rng(seed).random((n, len(INPUT_NAMES)))


def _worst_rmse(scores: Mapping[str, Mapping]) -> float:
    values = [_f(scores[name]["rmse"]) for name in ERROR_OUTPUTS if name in scores]
    values = [v for v in values if math.isfinite(v)]
    return max(values) if values else math.nan


# -- figure helpers -------------------------------------------------------------------------------


def _figure(nrows: int = 1, ncols: int = 1, size=(8.0, 5.5)):
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    return fig, fig.subplots(nrows, ncols, squeeze=False)


def _message(ax, text: str) -> None:
    """Draw ``text`` (a missing input) across ``ax``."""
    ax.text(
        0.5,
        0.5,
        text,
        transform=ax.transAxes,
        ha="center",
        va="center",
        wrap=True,
        fontsize=10,
        color="tab:red",
        bbox={"facecolor": "white", "edgecolor": "tab:red"},
    )


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=110)
    return path


# -- 1. cost against error -----------------------------------------------------------------------


def _ladder_rmse(level: Mapping, reference: Mapping) -> float:
    """Worst over ERROR_OUTPUTS of the RMSE of ``level`` to ``reference`` over the panel cases both ran
    (matched by impact; ok runs of both)."""
    impact = lambda case: tuple(_f(case.get(k)) for k in INPUT_NAMES)  # noqa: E731
    references = {impact(ref): ref for ref in reference["cases"]}
    pairs = [(case, references[impact(case)]) for case in level["cases"] if impact(case) in references]
    rmses = []
    for name in ERROR_OUTPUTS:
        deltas = [
            _f(case.get(name)) - _f(ref.get(name))
            for case, ref in pairs
            if case["status"] == "ok" and ref["status"] == "ok"
        ]
        deltas = [d for d in deltas if math.isfinite(d)]
        if deltas:
            rmses.append(math.sqrt(sum(d * d for d in deltas) / len(deltas)))
    return max(rmses) if rmses else math.nan


def _worst_delta(level: Mapping) -> float:
    """Worst |Δ| of Rn, Rt, RTE to the reference over the panel (``error_to_reference`` of the ladder)."""
    worst = [_f(case.get("error_to_reference")) for case in level["cases"]]
    worst = [w for w in worst if math.isfinite(w)]
    return max(worst) if worst else math.nan


def _median_wall(level: Mapping) -> float:
    walls = [_f(case.get("wall_time")) for case in level["cases"]]
    walls = [w for w in walls if math.isfinite(w)]
    return float(np.median(walls)) if walls else math.nan


def _per_query(speed: Mapping, method: str) -> tuple[float, int]:
    """(seconds per query at the largest batch measured, that batch size) of ``method`` in query_speed.json."""
    entries = speed["batched"][method]
    size = max(entries, key=int)
    return entries[size]["seconds"] / int(size), int(size)


def _cost_error_points(results: Mapping, scores: Mapping, own_costs: Mapping) -> tuple[list[dict], float]:
    """The points of figure 1 (family, label, cost [s], error [-], worst, note) and the reference's cost [s]."""
    points, reference_cost = [], math.nan
    ladder = results.get("fidelity_ladder")
    if ladder:
        reference = next(level for level in ladder["levels"] if level["name"] == ladder["reference"])
        reference_cost = _median_wall(reference)
        for level in ladder["levels"]:
            if level is reference or level["name"] not in COST_LEVELS:
                continue  # single-lever variants are on the ladder figure
            extrapolated = any(case.get("extrapolated") for case in level["cases"])
            points.append(
                {
                    "family": "YADE",
                    "label": level["name"],
                    "cost": _median_wall(level),
                    "error": _ladder_rmse(level, reference),
                    "worst": _worst_delta(level),
                    "extrapolated": extrapolated,
                    "note": "extrapolated wall time, error not measured"
                    if extrapolated
                    else f"RMSE to the reference over the {len(level['cases'])}-case panel",
                }
            )
    speed = results.get("query_speed")
    gp_cost = nn_cost = math.nan
    gp_note = "held-out split of surrogate_fit"
    if speed:
        gp_cost, size = _per_query(speed, "Surrogate.predict_mean (Rn)")
        nn_cost, _ = _per_query(speed, "cKDTree 1-NN (Rn)")
        gp_note += f"; cost of the {speed['model_training_runs']}-run model, batches of {size:,}"
    fit_json = results.get("surrogate_fit")
    if fit_json:
        curve = fit_json["learning_curve"]
        by_size = {
            row["n_train"]: 1.0 / row["predict_mean_Rn_per_second"] for row in (speed or {}).get("by_training_size", [])
        }
        for entry in curve:
            labelled = entry is curve[0]  # the others crowd the model's own star
            n = entry["n_train"]
            cost, note = (
                (
                    by_size[n],
                    "held-out split of surrogate_fit; cost of a model refitted on these "
                    f"{n} runs (query_speed by_training_size)",
                )
                if n in by_size
                else (gp_cost, gp_note)
            )
            points.append(
                {
                    "family": "GP",
                    "label": f"n={n}" if labelled else "",
                    "cost": cost,
                    "error": _worst_rmse(entry["holdout"]),
                    "note": note,
                }
            )
    labels = {
        "gp": ("GP (this model)", gp_cost),
        "nearest": ("1-NN look-up", nn_cost),
        "constant": ("constant coefficients", own_costs.get("constant", math.nan)),
        "bourrier": ("PlatRock Bourrier (fitted)", own_costs.get("bourrier", math.nan)),
    }
    for key, (label, cost) in labels.items():
        if key in scores:
            points.append(
                {
                    "family": key,
                    "label": label,
                    "cost": cost,
                    "error": _worst_rmse(scores[key]),
                    "note": "held-out runs of data_dir",
                }
            )
    return points, reference_cost


COST_LEVELS = ("thesis", "lean", "smoke")  # the named fidelity levels of rockbounce.runner
FAMILY_STYLE = {
    "YADE": ("o", "tab:blue", "YADE fidelity level: RMSE to the reference over the panel"),
    "GP": ("s", "tab:orange", "GP, learning curve (surrogate_fit): held-out RMSE to lean YADE"),
    "gp": ("*", "tab:orange", "GP, this model: held-out RMSE to lean YADE"),
    "nearest": ("D", "tab:green", "1-NN look-up (cKDTree), held-out"),
    "constant": ("P", "tab:grey", "constant coefficients (training mean), held-out"),
    "bourrier": ("X", "tab:red", "PlatRock Bourrier, fitted, held-out"),
}


def _figure_cost_vs_error(path: Path, points: list[dict], reference_cost: float, missing: list[str]) -> Path:
    fig, axes = _figure(size=(12.0, 6.0))
    ax = axes[0, 0]
    finite = [p["error"] for p in points if math.isfinite(p["error"]) and p["error"] > 0 and math.isfinite(p["cost"])]
    top = 1.5 * max(finite) if finite else 1.0
    drawn = 0
    for family, (marker, colour, label) in FAMILY_STYLE.items():
        members = [p for p in points if p["family"] == family and math.isfinite(p["cost"])]
        measured = [p for p in members if math.isfinite(p["error"]) and p["error"] > 0]
        if measured:
            ax.scatter(
                [p["cost"] for p in measured],
                [p["error"] for p in measured],
                marker=marker,
                color=colour,
                s=90 if marker == "*" else 50,
                label=label,
                zorder=3,
            )
            for p in measured:
                ax.annotate(p["label"], (p["cost"], p["error"]), textcoords="offset points", xytext=(5, 4), fontsize=7)
                if math.isfinite(p.get("worst", math.nan)):
                    ax.plot([p["cost"]] * 2, [p["error"], p["worst"]], color=colour, linewidth=0.8, alpha=0.6)
        unmeasured = [p for p in members if p.get("extrapolated")]
        if unmeasured:
            ax.scatter(
                [p["cost"] for p in unmeasured],
                [top] * len(unmeasured),
                marker="^",
                edgecolors=colour,
                facecolors="none",
                s=60,
                label="YADE level, extrapolated time (error not measured)",
                zorder=3,
            )
            for p in unmeasured:
                ax.annotate(p["label"], (p["cost"], top), textcoords="offset points", xytext=(5, -10), fontsize=7)
        drawn += len(measured) + len(unmeasured)
    if math.isfinite(reference_cost):
        ax.axvline(reference_cost, color="tab:blue", linestyle=":", label="YADE reference (error 0 by definition)")
    if any(math.isfinite(p.get("worst", math.nan)) for p in points):
        ax.plot([], [], color="tab:blue", linewidth=0.8, label="bar up to the worst |Δ| of Rn, Rt, RTE over the panel")
    if drawn:
        for text in missing:
            ax.plot([], [], " ", label=text)
        ax.set_xscale("log")
        ax.set_yscale("log")
        for text in ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0)).get_texts():
            if text.get_text() in missing:
                text.set_color("tab:red")
    elif missing:
        _message(ax, "\n".join(missing))
    ax.set_xlabel("cost per rebound [s] (log)")
    ax.set_ylabel("held-out error: worst of RMSE(Rn), RMSE(RTE) [-]")
    ax.set_title(FIGURES["cost_vs_error"])
    return _save(fig, path)


# -- 2. learning curve ---------------------------------------------------------------------------


def _figure_learning_curve(path: Path, fit_json: Mapping | None) -> Path:
    fig, axes = _figure(1, 2, size=(11.0, 4.8))
    left, right = axes[0]
    if fit_json:
        curve = fit_json["learning_curve"]
        for name in SCORED_OUTPUTS:
            rmse = [_f(entry["holdout"].get(name, {}).get("rmse")) for entry in curve]
            left.plot([entry["n_train"] for entry in curve], rmse, "o-", label=name)
            right.plot([entry["cpu_hours"] for entry in curve], rmse, "o-", label=name)
        for ax in (left, right):
            ax.set_yscale("log")
            ax.grid(alpha=0.3)
            ax.legend(title="held-out output")
        fig.suptitle(
            f"{FIGURES['learning_curve']} ({fit_json['sklearn_comparison']['n_holdout']} held-out runs, "
            f"{fit_json['machine']['date'][:10]})"
        )
    else:
        for ax in (left, right):
            _message(ax, hint("surrogate_fit"))
        fig.suptitle(FIGURES["learning_curve"])
    left.set_xlabel("training runs [-]")
    right.set_xlabel("YADE CPU time of the training runs [h]")
    for ax in (left, right):
        ax.set_ylabel("held-out RMSE [-]")
    left.set_title("against training runs")
    right.set_title("against simulation CPU-hours")
    return _save(fig, path)


# -- 3. fidelity ladder --------------------------------------------------------------------------


def _figure_fidelity_ladder(path: Path, ladder: Mapping | None) -> Path:
    fig, axes = _figure(size=(8.5, 5.5))
    ax = axes[0, 0]
    if ladder:
        worst = {level["name"]: _worst_delta(level) for level in ladder["levels"]}
        finite = [w for w in worst.values() if math.isfinite(w) and w > 0]
        top = 1.5 * max(finite) if finite else 1.0
        for level in ladder["levels"]:
            wall, name = _median_wall(level), level["name"]
            if not math.isfinite(wall):
                continue
            if name == ladder["reference"]:
                ax.axvline(wall, color="grey", linestyle=":", label=f"{name} (the truth here)")
            elif math.isfinite(worst[name]) and worst[name] > 0:
                ax.scatter([wall], [worst[name]], s=60, label=f"{name}", zorder=3)
                ax.annotate(name, (wall, worst[name]), textcoords="offset points", xytext=(5, 4), fontsize=7)
            else:
                ax.scatter(
                    [wall], [top], marker="^", s=70, label=f"{name} (extrapolated time, error not measured)", zorder=3
                )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.legend(fontsize=7, loc="best")
        title = f"{FIGURES['fidelity_ladder']} ({ladder['machine']['date'][:10]}, {ladder['machine']['cpus']} CPUs)"
    else:
        _message(ax, hint("fidelity_ladder"))
        title = FIGURES["fidelity_ladder"]
    ax.set_xlabel("median wall time per impact [s] (log)")
    ax.set_ylabel("worst |ΔRn|, |ΔRt|, |ΔRTE| to the reference over the panel [-]")
    ax.set_title(title)
    return _save(fig, path)


# -- 4. stability ----------------------------------------------------------------------------------


def _impact_label(radius, velocity, angle, omega) -> str:
    return f"R={radius:g} m, v={velocity:g} m/s, {angle:g}°, ω={omega:g} rad/s"


STABILITY_SWEEPS = ("guarded", "unguarded")  # benchmarks/stability_map.py


def _symmetry_points(ladder: Mapping | None, stability: Mapping | None) -> list[tuple[str, str, float]]:
    """(source, impact, |vt_out_ratio|) of every ok normal-incidence run in the ladder and stability JSON."""
    points = []
    for level in (ladder or {}).get("levels", []):
        for case in level["cases"]:
            if case["angle"] == 90.0 and case["status"] == "ok" and math.isfinite(_f(case.get("vt_out_ratio"))):
                impact = _impact_label(case["radius"], case["velocity"], case["angle"], case["omega"])
                points.append((f"ladder: {level['name']}", impact, abs(_f(case["vt_out_ratio"]))))
    for case in (stability or {}).get("cases", []):
        if case["impact"][2] == 90.0:
            for sweep in STABILITY_SWEEPS:
                for run in case[f"{sweep}_runs"]:
                    if run["status"] == "ok" and math.isfinite(_f(run.get("vt_out_ratio"))):
                        points.append(
                            (
                                f"stability, {sweep}: K={run['dt_factor']:g}",
                                _impact_label(*case["impact"]),
                                abs(_f(run["vt_out_ratio"])),
                            )
                        )
    return points


def _figure_stability(path: Path, stability: Mapping | None, ladder: Mapping | None, model) -> Path:
    fig, axes = _figure(2, 2, size=(13.0, 9.5))
    status_ax, symmetry_ax = axes[0]
    jitter_ax, restart_ax = axes[1]
    if stability:
        labels = []
        for case in stability["cases"]:
            for sweep, marker in zip(STABILITY_SWEEPS, "oD"):
                for run in case[f"{sweep}_runs"]:
                    status_ax.scatter(
                        run["dt_factor"],
                        len(labels),
                        color=STATUS_COLOURS.get(run["status"], "black"),
                        marker=marker,
                        s=60,
                    )
                labels.append(f"{_impact_label(*case['impact'])}: {sweep}")
        status_ax.set_yticks(range(len(labels)))
        status_ax.set_yticklabels(labels, fontsize=6)
        seen = {
            run["status"] for case in stability["cases"] for sweep in STABILITY_SWEEPS for run in case[f"{sweep}_runs"]
        }
        for status in sorted(seen):
            status_ax.scatter([], [], color=STATUS_COLOURS.get(status, "black"), label=status)
        status_ax.axvline(1.0, color="grey", linestyle=":", label="default dt (K = 1)")
        status_ax.set_xscale("log")
        status_ax.set_xticks(stability["unguarded_factors"], [f"{k:g}" for k in stability["unguarded_factors"]])
        status_ax.minorticks_off()
        status_ax.legend(fontsize=7)
        status_ax.set_title(f"dt stability map, {stability['level']} level ({stability['machine']['date'][:10]})")
    else:
        _message(status_ax, hint("stability_map"))
        status_ax.set_title("dt stability map")
    status_ax.set_xlabel("dt factor K (dt = K x default dt) [-] (log)")
    status_ax.set_ylabel("impact (radius, speed, angle, spin)")

    points = _symmetry_points(ladder, stability)
    if points:
        sources = list(dict.fromkeys(p[0] for p in points))
        for impact in dict.fromkeys(p[1] for p in points):
            chosen = [p for p in points if p[1] == impact]
            symmetry_ax.scatter([sources.index(p[0]) for p in chosen], [p[2] for p in chosen], label=impact, s=40)
        symmetry_ax.set_xticks(range(len(sources)))
        symmetry_ax.set_xticklabels(sources, rotation=60, ha="right", fontsize=7)
        symmetry_ax.axhline(0.0, color="grey", linewidth=0.8)
        symmetry_ax.legend(fontsize=7, title="normal impact")
    else:
        _message(symmetry_ax, f"{hint('fidelity_ladder')}\n{hint('stability_map')}\n(no ok normal-incidence run)")
    symmetry_ax.set_xlabel("run (ladder level or dt factor)")
    symmetry_ax.set_ylabel("|vt_out / |v_in|| at normal incidence [-] (0 = symmetric)")
    symmetry_ax.set_title("PFacet symmetry: tangential rebound of normal impacts")

    if model is not None:
        names = list(model.learnt_outputs)
        from .surrogate.process import JITTER_START

        relative = [
            model.processes[name].jitter / model.processes[name].hyperparameters.amplitude ** 2 for name in names
        ]
        starts = [len(model.reports[name].failed) for name in names]
        failed = [int(np.sum(model.reports[name].failed)) for name in names]
        jitter_ax.scatter(names, relative, s=60, color="tab:blue", label="jitter used in the Cholesky factor", zorder=3)
        jitter_ax.axhline(JITTER_START, color="grey", linestyle=":", label="start of the jitter search")
        jitter_ax.set_yscale("log")
        restart_ax.bar(names, starts, color="lightgrey", label="optimiser starts")
        restart_ax.bar(names, failed, color="tab:red", label="failed starts (non-finite likelihood)")
        for ax in (jitter_ax, restart_ax):
            ax.tick_params(axis="x", labelrotation=30, labelsize=8)
            ax.legend(fontsize=7)
    else:
        for ax in (jitter_ax, restart_ax):
            _message(ax, "no surrogate: pass --model model.nc (or ship rockbounce/data/model.nc)")
    jitter_ax.set_xlabel("learnt output")
    jitter_ax.set_ylabel("diagonal jitter / GP signal variance [-] (log)")
    jitter_ax.set_title("GP conditioning: jitter actually used")
    restart_ax.set_xlabel("learnt output")
    restart_ax.set_ylabel("optimiser starts [-]")
    restart_ax.set_title("GP conditioning: failed optimiser restarts")
    fig.suptitle(FIGURES["stability"])
    return _save(fig, path)


# -- 5. response surfaces ----------------------------------------------------------------------


def _response_rows(sweep: Sweep) -> tuple[str, str, str]:
    """The outputs of the three rows: Rt is undefined at normal incidence, where vt_out_ratio replaces it."""
    return ("Rn", "vt_out_ratio" if sweep.normal_incidence else "Rt", "RTE")


def _surrogate_curve(model, sweep: Sweep, radius: float, name: str):
    """(x, median, 2.5 %, 97.5 %) of ``name`` along ``sweep``, or None if the model does not predict it.

    Quantiles of the GP's Gaussian latent mapped through the output's monotone
    transform (exact); Rt = vt_out_ratio / cos(angle), drawn up to RT_MAX_ANGLE.
    """
    from .surrogate.validation import COVERAGE_Z

    learnt = "vt_out_ratio" if name == "Rt" else name
    if learnt not in model.learnt_outputs:
        return None
    parameter = DOMAIN[sweep.variable]
    x = np.linspace(parameter.low, parameter.high, CURVE_POINTS)
    X = sweep.inputs(radius, x)
    mu, sd = model.predict_latent(X, [learnt])[learnt]
    transform = model.transforms[learnt]
    curves = [transform.from_unbounded(mu + k * COVERAGE_Z * sd) for k in (0.0, -1.0, 1.0)]
    if name == "Rt":
        angle = X[:, INPUT_NAMES.index("angle")]
        cosine = np.where(angle <= RT_MAX_ANGLE, np.cos(np.radians(angle)), np.nan)
        curves = [c / cosine for c in curves]
    return x, *curves


def _figure_response_surfaces(path: Path, model, points: Mapping | None) -> Path:
    fig, axes = _figure(3, len(RESPONSE_SWEEPS), size=(16.0, 10.5))
    colours = dict(zip(RESPONSE_RADII, ("tab:blue", "tab:red")))
    runs = [run for run in (points or {}).get("runs", []) if run["status"] == "ok"]
    for column, sweep in enumerate(RESPONSE_SWEEPS):
        for row, name in enumerate(_response_rows(sweep)):
            ax = axes[row, column]
            for radius, colour in colours.items():
                curve = _surrogate_curve(model, sweep, radius, name) if model is not None else None
                if curve is not None:
                    x, median, low, high = curve
                    ax.plot(x, median, color=colour, label=f"surrogate median, R = {radius:g} m")
                    ax.fill_between(
                        x, low, high, color=colour, alpha=0.2, label=f"surrogate 95 % band, R = {radius:g} m"
                    )
                mine = [
                    run
                    for run in runs
                    if run["sweep"] == sweep.key
                    and run["radius"] == radius
                    and math.isfinite(_f(run.get(name)))
                    and not (name == "Rt" and run["angle"] > RT_MAX_ANGLE)
                ]
                if mine:
                    ax.scatter(
                        [run[sweep.variable] for run in mine],
                        [_f(run[name]) for run in mine],
                        color=colour,
                        edgecolors="black",
                        zorder=3,
                        s=35,
                        label=f"YADE, R = {radius:g} m",
                    )
            if model is None and row == 1:
                _message(ax, "no surrogate: pass --model model.nc")
            unit = "°" if sweep.variable == "angle" else DOMAIN[sweep.variable].units
            ax.set_xlabel(f"{sweep.variable} [{unit}]")
            ax.set_ylabel(f"{name} [-]" + (" (Rt undefined at 90°)" if name == "vt_out_ratio" else ""))
            if row == 0:
                ax.set_title(f"against {sweep.variable} ({sweep.describe()})", fontsize=9)
            ax.grid(alpha=0.3)
    legend = {}
    for ax in axes.flat:
        legend.update(zip(*reversed(ax.get_legend_handles_labels())))
    fig.legend(list(legend.values()), list(legend), loc="outside lower center", ncol=3, fontsize=8)
    title = FIGURES["response_surfaces"]
    if points is None:
        title += f" — YADE points {hint('response_points')}"
        fig.text(
            0.5,
            0.5,
            hint("response_points"),
            ha="center",
            color="tab:red",
            fontsize=14,
            alpha=0.8,
            bbox={"facecolor": "white", "edgecolor": "tab:red"},
        )
    fig.suptitle(title)
    return _save(fig, path)


# -- the page --------------------------------------------------------------------------------------


def _model_scores(model, train, holdout) -> tuple[dict, BourrierBaseline | None, list[str]]:
    """Held-out metrics of the GP and the baselines fitted on ``train`` (the functions ``validate`` uses).

    ``validate`` itself is not called: its k-fold refits the GP five times (minutes).
    """
    from .surrogate import ConstantBaseline, NearestNeighbourBaseline, holdout as score

    notes = []
    if train is None:
        notes.append("no training runs in data_dir (campaign_train*.nc or .h5): baselines not fitted")
        return {}, None, notes
    x, y, _ = train
    bourrier = BourrierBaseline(x, y)
    if holdout is None:
        notes.append("no held-out runs in data_dir (campaign_holdout*.nc or .h5): models not scored")
        return {}, bourrier, notes
    xh, yh, _ = holdout
    scores = {
        "constant": score(ConstantBaseline(x, y), xh, yh),
        "nearest": score(NearestNeighbourBaseline(x, y), xh, yh),
        "bourrier": score(bourrier, xh, yh),
    }
    if model is not None:
        scores["gp"] = score(model, xh, {name: v for name, v in yh.items() if name in model.learnt_outputs})
    return scores, bourrier, notes


def _own_costs(bourrier: BourrierBaseline | None, scores: Mapping) -> dict[str, float]:
    """Seconds per query of the constant model (a numpy broadcast) and the Bourrier model, measured here."""
    costs = {}
    if "constant" in scores:
        n = 10 * TIMING_QUERIES
        costs["constant"] = best_of(lambda: np.broadcast_to(np.float64(0.3), (n,)).copy(), 5) / n
    if bourrier is not None:
        x = domain_queries(TIMING_QUERIES)
        costs["bourrier"] = best_of(lambda: bourrier.predict(x)) / TIMING_QUERIES
    return costs


def _section_cost(points, scores, bourrier, own, here, results, missing) -> str:
    lines = [
        f"## 1. {FIGURES['cost_vs_error']}",
        "",
        f"![{FIGURES['cost_vs_error']}](cost_vs_error.png)",
        "",
        "Error = the worst of the held-out RMSE of Rn and of RTE (dimensionless) for the models fitted on "
        "runs (GP, 1-NN, constant, Bourrier: held-out runs of data_dir; learning curve: surrogate_fit's "
        "split). For YADE levels it is the same quantity against the reference level over the fidelity "
        "ladder's panel, with a bar up to the worst |Δ| of Rn, Rt, RTE there (its numerical error, which "
        "the training runs carry too). Cost = seconds per rebound: median YADE wall time per impact; GP "
        "and 1-NN = batched Rn query time of query_speed.json (one core); constant coefficients = a numpy "
        "broadcast and Bourrier = its vectorised formula, both timed by this report "
        f"({here['date']} on {here['host']}, {here['cpus']} CPUs, {TIMING_QUERIES} queries).",
    ]
    for name in ("fidelity_ladder", "query_speed", "surrogate_fit"):
        lines.append(
            f"- {name}: " + (f"measured {_when(results[name])}" if name in results else f"**{missing[name]}**")
        )
    rows = [
        (
            FAMILY_STYLE[p["family"]][2],
            p["label"],
            _fmt(p["cost"]),
            _fmt(p["error"]),
            _fmt(p.get("worst", math.nan)),
            p["note"],
        )
        for p in points
    ]
    lines += ["", _table(("model", "variant", "cost per rebound [s]", "error [-]", "worst abs Δ [-]", "note"), rows)]
    if scores:
        rows = [
            (
                label,
                *(_fmt(scores[key].get(name, {}).get("rmse")) for name in SCORED_OUTPUTS),
                *(_fmt(scores[key].get(name, {}).get("q2")) for name in SCORED_OUTPUTS),
            )
            for key, (_, _, label) in FAMILY_STYLE.items()
            if key in scores
        ]
        headers = ("model", *(f"RMSE {n}" for n in SCORED_OUTPUTS), *(f"Q2 {n}" for n in SCORED_OUTPUTS))
        lines += ["", "Held-out scores on data_dir's runs:", "", _table(headers, rows)]
    if bourrier is not None:
        p = bourrier.parameters
        lines += [
            "",
            f"PlatRock Bourrier model fitted by least squares on the training runs: R_t = {p['R_t']:.3f}, "
            f"v_half = {p['v_half']:.3f} m/s, phi = {p['phi']:g}° (adhesion bounce on "
            f"{100 * bourrier.adhesion_fraction:.0f} % of the training runs); "
            f"{own['bourrier']:.3g} s per rebound.",
        ]
    return "\n".join(lines)


def _section_learning(results, missing) -> str:
    lines = [f"## 2. {FIGURES['learning_curve']}", "", f"![{FIGURES['learning_curve']}](learning_curve.png)", ""]
    fit_json = results.get("surrogate_fit")
    if not fit_json:
        return "\n".join(lines + [f"**{missing['surrogate_fit']}**"])
    lines.append(f"Measured {_when(fit_json)}.")
    rows = [
        (e["n_train"], _fmt(e["cpu_hours"]), *(_fmt(e["holdout"].get(n, {}).get("rmse")) for n in SCORED_OUTPUTS))
        for e in fit_json["learning_curve"]
    ]
    replicated = fit_json.get("with_replicates")
    if replicated:
        rows.append(
            (
                f"{replicated['distinct_impacts']} impacts, {replicated['runs']} runs (replicates)",
                _fmt(replicated["cpu_hours"]),
                *(_fmt(replicated["holdout"].get(n, {}).get("rmse")) for n in SCORED_OUTPUTS),
            )
        )
    lines += ["", _table(("training runs", "CPU-hours [h]", *(f"held-out RMSE {n}" for n in SCORED_OUTPUTS)), rows)]
    rows = [
        (e["n"], e["outputs"], _fmt(e["fit_time_s"]), "synthetic" if e["synthetic"] else "campaign")
        for e in fit_json["fit_time"]
    ]
    lines += ["", "Fit time (3 restarts per output):", "", _table(("runs", "outputs", "fit time [s]", "data"), rows)]
    comparison = fit_json["sklearn_comparison"]
    rows = [
        (
            key,
            _fmt(comparison[key]["fit_time_s"]),
            *(_fmt(comparison[key]["holdout"].get(n, {}).get("rmse")) for n in SCORED_OUTPUTS),
        )
        for key in ("rockbounce", "sklearn")
    ]
    lines += [
        "",
        f"Against scikit-learn's GaussianProcessRegressor ({comparison['n_train']} training, "
        f"{comparison['n_holdout']} held-out runs):",
        "",
        _table(("GP", "fit time [s]", *(f"RMSE {n}" for n in SCORED_OUTPUTS)), rows),
    ]
    return "\n".join(lines)


def _section_ladder(results, missing) -> str:
    lines = [f"## 3. {FIGURES['fidelity_ladder']}", "", f"![{FIGURES['fidelity_ladder']}](fidelity_ladder.png)", ""]
    ladder = results.get("fidelity_ladder")
    if not ladder:
        return "\n".join(lines + [f"**{missing['fidelity_ladder']}**"])
    reference = next(level for level in ladder["levels"] if level["name"] == ladder["reference"])
    rows = []
    for level in ladder["levels"]:
        ok = sum(case["status"] == "ok" for case in level["cases"])
        rows.append(
            (
                level["name"],
                _fmt(_median_wall(level)),
                _fmt(_worst_delta(level)),
                _fmt(_ladder_rmse(level, reference)),
                f"{ok}/{len(level['cases'])}",
                "yes" if any(c.get("extrapolated") for c in level["cases"]) else "",
            )
        )
    lines += [
        f"Measured {_when(ladder)}; default level `{ladder['default']}`; reference: lean physics on a larger "
        f"membrane, dt halved until the coefficients move < {ladder['converged_when']}.",
        "",
        _table(
            (
                "level",
                "median wall time [s]",
                "worst abs Δ of Rn, Rt, RTE [-]",
                "worst RMSE(Rn, RTE) [-]",
                "ok runs",
                "extrapolated",
            ),
            rows,
        ),
    ]
    for key, perturbation in (
        ("scatter", "with the angle lowered by k × {angle_shift_deg:g}°"),
        ("grid_scatter", "with the membrane grid shifted within a cell"),
    ):
        scatter = ladder.get(key) or []
        if not scatter:
            continue
        rows = []
        for entry in scatter:
            for name in ERROR_OUTPUTS_WITH_RT:
                lean, ref = entry["lean"], entry["reference"]
                rows.append(
                    (
                        ", ".join(_fmt(v) for v in entry["case"]),
                        name,
                        f"{_fmt(lean['mean'][name])} ± {_fmt(lean['std'][name])}",
                        f"{_fmt(ref['mean'][name])} ± {_fmt(ref['std'][name])}",
                        f"{_fmt(entry['mean_difference'][name])} ± {_fmt(entry['standard_error'][name])}",
                    )
                )
        lines += [
            "",
            f"Scatter: {scatter[0]['ensemble_size']} impacts per level {perturbation.format(**scatter[0])} "
            "(mean ± sample std; difference ± its standard error).",
            "",
            _table(("impact (R, v, angle, ω)", "coefficient", "lean", "reference", "lean − reference"), rows),
        ]
    return "\n".join(lines)


def _section_stability(results, missing, model) -> str:
    lines = [f"## 4. {FIGURES['stability']}", "", f"![{FIGURES['stability']}](stability.png)", ""]
    stability = results.get("stability_map")
    if stability:
        rows = [
            (
                _impact_label(*c["impact"]),
                _fmt(c["default_travel_per_step"]),
                _fmt(c["guard_margin"]),
                *(
                    _fmt(c[f"{sweep}_{key}"])
                    for sweep in STABILITY_SWEEPS
                    for key in ("largest_ok_factor_below_first_failure", "smallest_failing_factor")
                ),
            )
            for c in stability["cases"]
        ]
        lines += [
            f"Stability map measured {_when(stability)}. Guarded: the level as a campaign runs it (a dt at "
            "which the contact point moves more than its travel limit a step is refused); unguarded: that "
            "refusal off, failures are the integration's own (NaN, energy growth, block through the membrane).",
            "",
            _table(
                (
                    "impact",
                    "contact travel a step at K = 1 [element radii]",
                    "travel limit / travel",
                    "guarded: largest ok K",
                    "guarded: first failing K",
                    "unguarded: largest ok K",
                    "unguarded: first failing K",
                ),
                rows,
            ),
        ]
    else:
        lines.append(f"**{missing['stability_map']}**")
    points = _symmetry_points(results.get("fidelity_ladder"), stability)
    if points:
        lines += [
            "",
            "PFacet symmetry, |vt_out / |v_in|| of the normal impacts (0 for a symmetric membrane):",
            "",
            _table(("run", "impact", "abs vt_out_ratio [-]"), [(s, i, _fmt(v)) for s, i, v in points]),
        ]
    if model is not None:
        rows = [
            (
                name,
                _fmt(model.processes[name].jitter),
                _fmt(model.processes[name].jitter / model.processes[name].hyperparameters.amplitude ** 2),
                len(model.reports[name].failed),
                int(np.sum(model.reports[name].failed)),
                _fmt(np.nanmin(model.reports[name].negative_log_likelihood), ".5g"),
            )
            for name in model.learnt_outputs
        ]
        lines += [
            "",
            "GP conditioning of the surrogate:",
            "",
            _table(("output", "jitter [-]", "jitter / amplitude²", "starts", "failed starts", "best NLL"), rows),
        ]
    return "\n".join(lines)


def _section_response(results, missing, model) -> str:
    lines = [
        f"## 5. {FIGURES['response_surfaces']}",
        "",
        f"![{FIGURES['response_surfaces']}](response_surfaces.png)",
        "",
        "Like the thesis' Figs 40–44, for R = "
        + " and ".join(f"{r:g} m" for r in RESPONSE_RADII)
        + ": "
        + "; ".join(f"against {s.variable} at {s.describe()}" for s in RESPONSE_SWEEPS)
        + ".",
        "Surrogate: median and 95 % band = the 2.5 % and 97.5 % quantiles of its Gaussian predictive on the "
        "transformed scale mapped back through the output transform (exact for these monotone transforms, "
        "so the band stays in the physical range; the std the surrogate reports is a 68.3 % half-width). "
        f"Rt = vt_out_ratio / cos(angle) is drawn up to {RT_MAX_ANGLE:g}°; at normal incidence Rt is "
        "undefined and vt_out / |v_in| is drawn instead.",
    ]
    if model is None:
        lines.append("**No surrogate: pass --model model.nc.**")
    points = results.get("response_points")
    if points:
        runs = points["runs"]
        bad = [run for run in runs if run["status"] != "ok"]
        lines.append(
            f"YADE points: fidelity `{points['fidelity']}`, {len(runs) - len(bad)} of {len(runs)} runs ok, "
            f"measured {_when(points)}."
        )
        if bad:
            lines += [
                "",
                _table(
                    ("impact", "status", "message"),
                    [
                        (_impact_label(r["radius"], r["velocity"], r["angle"], r["omega"]), r["status"], r["message"])
                        for r in bad
                    ],
                ),
            ]
    else:
        lines.append(f"**YADE points {missing['response_points']}**")
    return "\n".join(lines)


def _section_table6(results, missing) -> str:
    lines = ["## 6. Thesis Table 6 against the backend", ""]
    table6 = results.get("thesis_table6")
    if not table6:
        return "\n".join(lines + [f"**{missing['thesis_table6']}**"])
    quantities = {
        "penetration_max": ("maximum penetration", "m", 1.0),
        "force_max": ("peak contact force", "MN", 1e-6),
        "time_to_max_penetration": ("time to maximum penetration", "ms", 1e3),
    }
    rows = []
    for row in table6["rows"]:
        for key, (label, unit, scale) in quantities.items():
            rows.append(
                (
                    _fmt(row["velocity"], "g"),
                    f"{label} [{unit}]",
                    _fmt(_f(row[key]) * scale),
                    _fmt(_f(row[f"{key}_thesis"]) * scale),
                    _fmt(100 * _f(row[f"{key}_relative_error"]), "+.1f"),
                    f"±{100 * table6['tolerance'][key]:g} %",
                    "yes" if row[f"{key}_within_target"] else "**no**",
                    row["status"] + (f" ({row['message']})" if row.get("message") else ""),
                )
            )
    lines += [
        f"{table6['description']}; fidelity `{table6['fidelity']}`, dt factor {table6['dt_factor']:g}; "
        f"measured {_when(table6)}.",
        "",
        _table(
            (
                "v_in [m/s]",
                "quantity",
                "backend",
                "thesis (system with PFacets)",
                "error [%]",
                "target",
                "within target",
                "status",
            ),
            rows,
        ),
    ]
    return "\n".join(lines)


def _section_timings(results, missing, here, refresh_codes) -> str:
    rows = []
    for name in BENCHMARKS:
        if name in results:
            m = results[name]["machine"]
            rows.append(
                (
                    f"benchmarks/{name}.py",
                    m.get("date", "?"),
                    m.get("host", "?"),
                    m.get("cpus", "?"),
                    _fmt(m.get("load_average_at_start", [math.nan])[0], ".2f"),
                    f"`{m['scene_sha256']}`" if "scene_sha256" in m else "not recorded (before 0.2.0)",
                )
            )
        else:
            rows.append((f"benchmarks/{name}.py", f"**{missing[name]}**", "", "", "", ""))
    rows.append(
        (
            "this report (constant, Bourrier costs)",
            here["date"],
            here["host"],
            here["cpus"],
            _fmt(os.getloadavg()[0], ".2f"),
            "",
        )
    )
    lines = [
        "## Where and when every timing was measured",
        "",
        "The scene column is the SHA-256 (first 12 digits) of the YADE scene script the benchmark ran; "
        "results written before rockbounce 0.2.0 come from the scene whose membrane lacked its nodes' mass.",
        "",
        _table(("timing", "date (UTC)", "host", "CPUs", "load average at start", "scene"), rows),
    ]
    failed = {name: code for name, code in refresh_codes.items() if code != 0}
    if failed:
        lines += [
            "",
            "**--refresh: "
            + ", ".join(f"benchmarks/{n}.py exited with {c}" for n, c in failed.items())
            + "; their JSON (if any) is from an earlier run.**",
        ]
    speed = results.get("query_speed")
    if speed:
        sizes = sorted({size for entries in speed["batched"].values() for size in entries}, key=int)
        rows = [
            (method, *(_fmt(entries.get(size, {}).get("per_second"), ".3g") for size in sizes))
            for method, entries in speed["batched"].items()
        ]
        single = "; ".join(f"{name} {_fmt(us)} µs" for name, us in speed["single_call_us"].items())
        impacts = (
            f" at {speed['model_distinct_impacts']} distinct impacts"
            if speed.get("model_distinct_impacts", speed["model_training_runs"]) != speed["model_training_runs"]
            else ""
        )
        lines += [
            "",
            f"Query throughput [queries/s] on one core, {_when(speed)}; surrogate of "
            f"{speed['model_training_runs']} runs{impacts}; one call in a Python loop: {single}.",
            "",
            _table(("method", *(f"{int(s):,} queries" for s in sizes)), rows),
        ]
    scaling = results.get("campaign_scaling")
    if scaling:
        overhead, threads = scaling["overhead"], scaling["threads_vs_side_by_side"]
        rows = [
            ("runs per hour, 1 worker", _fmt(scaling["one_worker"]["runs_per_hour"])),
            ("runs per hour, 2 workers", _fmt(scaling["two_workers"]["runs_per_hour"])),
            ("speed-up with 2 workers", _fmt(scaling["speedup_2_workers"])),
            ("YADE start-up [s]", _fmt(overhead["yade_startup_s"])),
            ("median scene building [s]", _fmt(overhead["median_building_s"])),
            ("median time integration [s]", _fmt(overhead["median_integration_s"])),
            ("impacts per hour, 1 impact on 2 threads", _fmt(threads["impacts_per_hour_threads"])),
            ("impacts per hour, 2 impacts side by side", _fmt(threads["impacts_per_hour_side_by_side"])),
        ]
        for name, ratio in scaling.get("machine_ceiling_2_processes", {}).items():
            rows.append((f"machine ceiling: 2 processes / 1, {name.replace('_', '-')} loop", _fmt(ratio)))
        lines += [
            "",
            f"Campaign throughput, fidelity `{scaling['fidelity']}`, {_when(scaling)}:",
            "",
            _table(("quantity", "value"), rows),
        ]
    return "\n".join(lines)


def build_report(
    out_dir, *, data_dir="data", model=None, results_dir="benchmarks/results", refresh: bool = False
) -> Path:
    """Write the figures and ``out_dir/index.md``; return the page's path.

    ``data_dir``: the shipped model's training campaigns (``shipped.SHIPPED_TRAINING``) and the held-out
    campaigns ``rockbounce validate`` pools (``shipped.SHIPPED_HOLDOUTS``; each ``.nc``, else the ``.h5``
    store, those found) whose ok runs fit and score the baselines; ``model``: a ``Surrogate``, a
    path to one, or None for the shipped model (if any);
    ``results_dir``: the benchmarks' JSON; ``refresh``: re-run every benchmark
    script first (``refresh_benchmarks``, hours of YADE) instead of using the cached JSON.
    """
    from .shipped import SHIPPED_HOLDOUTS, SHIPPED_TRAINING

    out_dir, data_dir, results_dir = Path(out_dir), Path(data_dir), Path(results_dir)
    refresh_codes = refresh_benchmarks(results_dir) if refresh else {}
    out_dir.mkdir(parents=True, exist_ok=True)
    here = machine()
    results, missing = _load_results(results_dir)
    surrogate, model_label = _surrogate(model)
    train = _campaign(data_dir, [Path(path).stem for path in SHIPPED_TRAINING])
    holdout = _campaign(data_dir, [Path(path).stem for path in SHIPPED_HOLDOUTS])
    scores, bourrier, notes = _model_scores(surrogate, train, holdout)
    own = _own_costs(bourrier, scores)
    points, reference_cost = _cost_error_points(results, scores, own)

    figure_missing = [missing[name] for name in ("fidelity_ladder", "surrogate_fit", "query_speed") if name in missing]
    _figure_cost_vs_error(out_dir / "cost_vs_error.png", points, reference_cost, figure_missing + notes)
    _figure_learning_curve(out_dir / "learning_curve.png", results.get("surrogate_fit"))
    _figure_fidelity_ladder(out_dir / "fidelity_ladder.png", results.get("fidelity_ladder"))
    _figure_stability(
        out_dir / "stability.png", results.get("stability_map"), results.get("fidelity_ladder"), surrogate
    )
    _figure_response_surfaces(out_dir / "response_surfaces.png", surrogate, results.get("response_points"))

    data_lines = [
        f"- {role} runs: " + (f"`{found[2]}` ({len(found[0])} ok runs)" if found else "none found")
        for role, found in (("training", train), ("held-out", holdout))
    ]
    provenance = json.dumps(_provenance_summary(surrogate.provenance)) if surrogate is not None else ""
    sections = [
        "# rockbounce: rebound models, benchmarks and validation",
        "",
        f"Built {here['date']} on {here['host']} ({here['cpus']} CPUs) by rockbounce {rockbounce.__version__} "
        f"from `{results_dir}`.",
        "",
        f"- surrogate: {model_label}" + (f"; provenance `{provenance}`" if provenance else ""),
        *data_lines,
        *(f"- {note}" for note in notes),
        *(
            [
                "",
                "**Not yet measured:** "
                + "; ".join(f"`benchmarks/{name}.py`" for name in missing)
                + " (run `.venv/bin/python benchmarks/NAME.py`, or `rockbounce report --refresh`).",
            ]
            if missing
            else []
        ),
        "",
        _section_timings(results, missing, here, refresh_codes),
        "",
        _section_cost(points, scores, bourrier, own, here, results, missing),
        "",
        _section_learning(results, missing),
        "",
        _section_ladder(results, missing),
        "",
        _section_stability(results, missing, surrogate),
        "",
        _section_response(results, missing, surrogate),
        "",
        _section_table6(results, missing),
        "",
    ]
    page = out_dir / "index.md"
    page.write_text("\n".join(sections))
    return page


# -- command line ----------------------------------------------------------------------------------


def add_arguments(parser) -> None:
    """The options of ``rockbounce report`` on an argparse (sub)parser."""
    parser.add_argument("--data", default="data", help="directory of the training and held-out campaigns (.nc or .h5)")
    parser.add_argument("--model", help="surrogate file (default: the shipped one, if any)")
    parser.add_argument("--out", default="report", help="output directory of index.md and the figures")
    parser.add_argument("--results", default="benchmarks/results", help="directory of the benchmarks' JSON")
    parser.add_argument(
        "--refresh",
        action="store_true",
        help="re-run the benchmark scripts first (hours of YADE) instead of using their JSON",
    )


def run(args) -> int:
    """Build the report from parsed ``add_arguments`` options; print the page's path."""
    page = build_report(args.out, data_dir=args.data, model=args.model, results_dir=args.results, refresh=args.refresh)
    print(f"wrote {page}")
    return 0
