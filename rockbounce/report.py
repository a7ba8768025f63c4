"""``rockbounce report``: figures and one Markdown page of a user's own campaigns and model.

Campaign stores (or their NetCDF exports) and a surrogate file in; into ``out_dir``:

* ``campaigns.png``: every design parameter of every run, ``ok`` runs apart from the others
  (where the scene failed), and the wall time per run;
* ``holdout.png`` (with held-out campaigns): the model's median against the runs, with its own
  95 % interval, for Rn, the tangential coefficient and RTE;
* ``response.png``: Rn, Rt and RTE against the angle at three speeds, with the 95 % interval;
* ``sensitivity.png``: first-order and total Sobol indices of Rn, Rt and RTE on the model;
* ``index.md``: the page, with the campaigns' counts by status and the held-out scores.

It knows nothing of the project's benchmarks: their research page is ``docs/``, built by
``make docs`` from ``benchmarks/results``.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Iterable

import numpy as np

from .space import DESIGN_LIMITS, STATUSES

SCORED_OUTPUTS = ("Rn", "vt_out_ratio", "RTE")
RESPONSE_OUTPUTS = ("Rn", "Rt", "RTE")
INTERVAL = 0.95
CURVE_POINTS = 81
RT_MAX_ANGLE = 80.0  # degree: Rt = vt_out / vt_in is drawn below this only (vt_in -> 0 at 90)
STATUS_COLOURS = {
    "ok": "tab:green",
    "unstable": "tab:red",
    "not_separated": "tab:orange",
    "no_contact": "tab:grey",
    "timeout": "tab:purple",
    "crashed": "black",
    "pending": "lightgrey",
}


def _campaign(path: Path) -> dict:
    """A campaign file's design parameters, statuses and wall times."""
    import xarray as xr

    with xr.open_dataset(path, engine="h5netcdf") as ds:
        names = (
            tuple(json.loads(ds.attrs["design_parameters"]))
            if "design_parameters" in ds.attrs
            else ("radius", "velocity", "angle", "omega")
        )
        return {
            "name": path.name,
            "parameters": names,
            "design": {name: ds[name].values.astype(float) for name in names},
            "status": ds["status"].values.astype(str),
            "wall_time": ds["wall_time"].values.astype(float),
        }


def _table(headers, rows) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    return "\n".join(lines + ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows])


def _number(value, digits: int = 3) -> str:
    return "–" if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def campaigns_figure(path: Path, campaigns: list[dict]) -> Path:
    """One panel per design parameter (runs by status along it) and one of wall times."""
    plt = _pyplot()
    names = list(dict.fromkeys(name for campaign in campaigns for name in campaign["parameters"]))
    fig, axes = plt.subplots(1, len(names) + 1, figsize=(2.6 * (len(names) + 1), 3.2), squeeze=False)
    for ax, name in zip(axes[0], names):
        for row, campaign in enumerate(campaigns):
            if name not in campaign["design"]:
                continue
            for status in ("pending", *STATUSES):
                mine = campaign["status"] == status
                if mine.any():
                    jitter = row + 0.3 * np.random.default_rng(row).uniform(-1, 1, mine.sum())
                    ax.scatter(
                        campaign["design"][name][mine],
                        jitter,
                        s=6,
                        color=STATUS_COLOURS[status],
                        label=status if ax is axes[0][0] and row == 0 else None,
                    )
        ax.set_xlabel(f"{name} [{DESIGN_LIMITS[name].units}]", fontsize=8)
        ax.set_yticks(
            range(len(campaigns)),
            [c["name"] for c in campaigns] if ax is axes[0][0] else [""] * len(campaigns),
            fontsize=7,
        )
    walls = axes[0][-1]
    for campaign in campaigns:
        finished = np.isfinite(campaign["wall_time"])
        if finished.any():
            walls.hist(campaign["wall_time"][finished], bins=30, histtype="step", label=campaign["name"])
    walls.set_xlabel("wall time per run [s]", fontsize=8)
    axes[0][0].legend(fontsize=6, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def holdout_figure(path: Path, model, X: np.ndarray, Y: dict) -> Path:
    """The model's median against the held-out runs, with its own 95 % interval."""
    plt = _pyplot()
    names = [name for name in SCORED_OUTPUTS if name in model.outputs and name in Y]
    predicted = model.predict_with_intervals(X, names, (INTERVAL,), interval_names=names)
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 4.0), squeeze=False)
    for ax, name in zip(axes[0], names):
        median, _, intervals = predicted[name]
        low, high = intervals[INTERVAL]
        y = Y[name]
        keep = np.isfinite(y)
        ax.errorbar(
            y[keep],
            median[keep],
            yerr=[median[keep] - low[keep], high[keep] - median[keep]],
            fmt="o",
            markersize=3,
            alpha=0.5,
            elinewidth=0.6,
        )
        edges = [min(y[keep].min(), low[keep].min()), max(y[keep].max(), high[keep].max())]
        ax.plot(edges, edges, color="grey", linewidth=0.8)
        ax.set_xlabel(f"{name}, held-out runs")
        ax.set_ylabel(f"{name}, model median and its {INTERVAL:.0%} interval")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _middle_query(model, angles: np.ndarray, velocity: float) -> np.ndarray:
    """Queries along ``angles`` at ``velocity``, every other input at the middle of its range."""
    middle = 0.5 * (model.domain_low + model.domain_high)
    if "radius" in model.input_names:  # the radius at the geometric middle (its log scale)
        middle[model.input_names.index("radius")] = math.sqrt(
            model.domain_low[model.input_names.index("radius")] * model.domain_high[model.input_names.index("radius")]
        )
    spin = model.input_names.index("omega" if "omega" in model.input_names else "spin_ratio")
    middle[spin] = 0.0
    X = np.tile(middle, (len(angles), 1))
    X[:, model.input_names.index("angle")] = angles
    X[:, model.input_names.index("velocity")] = velocity
    return X


def response_figure(path: Path, model) -> Path:
    """Rn, Rt and RTE against the angle at three speeds across the domain, with the 95 % interval."""
    plt = _pyplot()
    names = [name for name in RESPONSE_OUTPUTS if name in model.outputs]
    angle = model.input_names.index("angle")
    velocity = model.input_names.index("velocity")
    angles = np.linspace(model.domain_low[angle], model.domain_high[angle], CURVE_POINTS)
    speeds = np.geomspace(model.domain_low[velocity], model.domain_high[velocity], 3)
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 3.6), squeeze=False)
    for speed in speeds:
        X = _middle_query(model, angles, speed)
        predicted = model.predict_with_intervals(X, names, (INTERVAL,), interval_names=names)
        for ax, name in zip(axes[0], names):
            median, _, intervals = predicted[name]
            shown = angles <= RT_MAX_ANGLE if name == "Rt" else slice(None)
            (line,) = ax.plot(angles[shown], median[shown], label=f"{speed:.3g} m/s")
            low, high = intervals[INTERVAL]
            ax.fill_between(angles[shown], low[shown], high[shown], color=line.get_color(), alpha=0.15)
            ax.set_xlabel("angle [degree]")
            ax.set_ylabel(name)
    axes[0][0].legend(fontsize=7, title="speed", title_fontsize=7)
    fig.suptitle("other inputs at the middle of their ranges, no spin", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def sensitivity_figure(path: Path, indices: dict) -> Path:
    """First-order (S1) and total (ST) Sobol indices per output, with their bootstrap intervals."""
    plt = _pyplot()
    outputs = list(indices["indices"])
    fig, axes = plt.subplots(1, len(outputs), figsize=(4.2 * len(outputs), 3.4), squeeze=False)
    for ax, name in zip(axes[0], outputs):
        entry = indices["indices"][name]
        inputs = list(entry["S1"])
        positions = np.arange(len(inputs))
        for offset, key in ((-0.2, "S1"), (0.2, "ST")):
            values = np.array([entry[key][i] for i in inputs])
            errors = np.array(
                [
                    [values[k] - entry[f"{key}_low"][i], entry[f"{key}_high"][i] - values[k]]
                    for k, i in enumerate(inputs)
                ]
            ).T
            ax.bar(positions + offset, values, width=0.4, yerr=np.maximum(errors, 0.0), capsize=2, label=key)
        ax.set_xticks(positions, inputs, rotation=30, fontsize=7)
        ax.set_title(name)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def build_report(out_dir, campaigns: Iterable = (), model=None, holdouts: Iterable = ()) -> Path:
    """Write the figures and ``index.md`` into ``out_dir``; return the page's path.

    ``campaigns``, ``holdouts``: campaign files (stores or NetCDF exports); ``model``: a surrogate
    file (None: the shipped one, when there is one)."""
    from .api.query import default_model_path, resolve_model
    from .api.sensitivity import sobol_indices
    from .surrogate.training import read_campaigns
    from .surrogate.validation import metrics

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    campaigns, holdouts = [Path(p) for p in campaigns], [Path(p) for p in holdouts]
    parts = ["# rockbounce report", ""]
    if campaigns:
        loaded = [_campaign(path) for path in campaigns]
        rows = [
            [
                c["name"],
                len(c["status"]),
                *(int((c["status"] == s).sum()) for s in ("pending", *STATUSES)),
                _number(float(np.nansum(c["wall_time"])) / 3600, 3),
            ]
            for c in loaded
        ]
        parts += [
            "## Campaigns",
            "",
            _table(["campaign", "runs", "pending", *STATUSES, "CPU-hours"], rows),
            "",
            f"![campaigns]({campaigns_figure(out / 'campaigns.png', loaded).name})",
            "",
        ]
    if model is not None or default_model_path().exists():
        surrogate = resolve_model(model)
        parts += [
            "## Model",
            "",
            f"{len(surrogate.inputs)} training runs, inputs {', '.join(surrogate.input_names)}, "
            f"kernel {surrogate.kernel}, outputs {', '.join(surrogate.learnt_outputs)}.",
            "",
        ]
        if holdouts:
            X, Y, _ = read_campaigns(holdouts)
            names = [name for name in SCORED_OUTPUTS if name in surrogate.outputs and name in Y]
            predicted = surrogate.predict_with_intervals(X, names, (0.68, 0.95, 0.99), interval_names=names)
            rows = []
            for name in names:
                median, std, intervals = predicted[name]
                scores = metrics(Y[name], median, std, intervals)
                rows.append(
                    [
                        name,
                        _number(scores["rmse"]),
                        _number(scores["q2"]),
                        " / ".join(_number(scores[f"coverage{level}"]) for level in (68, 95, 99)),
                    ]
                )
            parts += [
                f"Held-out runs ({', '.join(p.name for p in holdouts)}, {len(X)} ok runs):",
                "",
                _table(["output", "RMSE", "Q²", "coverage of its 68 / 95 / 99 % intervals"], rows),
                "",
                f"![held-out]({holdout_figure(out / 'holdout.png', surrogate, X, Y).name})",
                "",
            ]
        parts += [f"![response]({response_figure(out / 'response.png', surrogate).name})", ""]
        indices = sobol_indices(surrogate)
        parts += [
            "Sobol indices over the domain (`rockbounce sensitivity` for a sub-range):",
            "",
            f"![sensitivity]({sensitivity_figure(out / 'sensitivity.png', indices).name})",
            "",
        ]
    page = out / "index.md"
    page.write_text("\n".join(parts) + "\n")
    return page


def add_arguments(parser) -> None:
    """The options of ``rockbounce report`` on an argparse (sub)parser."""
    parser.add_argument("--campaign", action="append", default=[], help="a campaign file (repeat for several)")
    parser.add_argument("--holdout", action="append", default=[], help="a held-out campaign file to score the model on")
    parser.add_argument("--model", help="surrogate file (default: the shipped one, if any)")
    parser.add_argument("--out", default="report", help="output directory of index.md and the figures")
    for retired in ("--data", "--results"):  # the benchmark report's: refused with what replaced them
        parser.add_argument(retired, help=argparse.SUPPRESS)
    parser.add_argument("--refresh", action="store_true", help=argparse.SUPPRESS)


def run(args) -> int:
    """Build the report from parsed ``add_arguments`` options; print the page's path."""
    from .space import ParameterError

    if args.data is not None:
        raise ParameterError("--data", args.data, "the campaign files themselves: --campaign FILE (repeat)")
    if args.results is not None or args.refresh:
        raise ParameterError(
            "--results" if args.results is not None else "--refresh",
            args.results or True,
            "nothing: the benchmarks' research page is built by `make docs` from benchmarks/results",
        )
    page = build_report(args.out, campaigns=args.campaign, model=args.model, holdouts=args.holdout)
    print(f"wrote {page}")
    return 0
