"""Command line: ``rockbounce simulate|campaign|export|train|validate|predict|sensitivity|report``."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

from rockbounce.shipped import SHIPPED_HOLDOUTS, SHIPPED_TRAINING  # noqa: F401  (named here since 0.2.0)
from rockbounce.space import DEFAULT_DENSITY, NORMAL_OUTPUTS, SPIN_OUTPUTS, SUPPORT_LAWS, ParameterError


def _json_default(value):
    return None if isinstance(value, float) and math.isnan(value) else str(value)


def _print_json(payload) -> None:
    clean = json.loads(json.dumps(payload, default=_json_default).replace("NaN", "null"))
    print(json.dumps(clean, indent=2, sort_keys=True))


def cmd_simulate(args) -> int:
    from rockbounce.runner import LEVELS, simulate

    embankment = {}
    for text in args.embankment:
        name, _, value = text.partition("=")
        try:
            embankment[name.strip()] = float(value)
        except ValueError:
            raise ParameterError(name.strip() or "embankment", value, "NAME=VALUE with a number") from None
    result = simulate(
        args.radius,
        args.velocity,
        args.angle,
        args.omega,
        density=args.density,
        support=args.support,
        pfacets=not args.no_pfacets,
        fidelity=args.fidelity,
        dt_factor=args.dt_factor,
        timeout=args.timeout,
        threads=args.threads,
        embankment=embankment or None,
    )
    if args.json:
        _print_json(result.to_dict())
    else:
        out = result.outputs
        print(f"status: {result.status}" + (f" ({result.message})" if result.message else ""))
        for name in (
            "Rn",
            "Rt",
            "RTE",
            "R_omega",
            "vn_out_ratio",
            "vt_out_ratio",
            "force_max",
            "penetration_max",
            "contact_duration",
            "time_to_max_penetration",
            "wall_time",
            "steps",
            "dt",
        ):
            if name in out:
                print(f"  {name:>24} = {out[name]:.6g}")
        print(f"  fidelity {args.fidelity}: {dict(LEVELS[args.fidelity])}")
    return 0 if result.status == "ok" else 3


def cmd_campaign_run(args) -> int:
    from rockbounce.campaign import run_campaign
    from rockbounce.dataset import Store
    from rockbounce.sampler import parse_fix, parse_range
    from rockbounce.space import CAMPAIGN_DOMAINS, domain_of

    if args.domain is not None:
        domain = CAMPAIGN_DOMAINS[args.domain]
    elif os.path.exists(args.store):
        domain = domain_of(Store.open(args.store).parameters)
    else:
        domain = CAMPAIGN_DOMAINS["thesis"]
    fix = dict(parse_fix(text, domain) for text in args.fix)
    ranges = dict(parse_range(text, domain) for text in args.range)
    summary = run_campaign(
        args.store,
        n=args.n,
        seed=args.seed,
        fix=fix,
        ranges=ranges,
        fidelity=args.fidelity,
        support=args.support,
        pfacets=not args.no_pfacets,
        density=args.density,
        workers=args.workers,
        scheduler=args.scheduler,
        retry_failed=args.retry_failed,
        extend=args.extend,
        timeout=args.timeout,
        progress=not args.quiet,
        # every impact at the asked step, the slow ones too
        fidelity_overrides=None if args.dt_safety is None else {"dt_safety": args.dt_safety, "slow_speed": None},
        adaptive=args.adaptive,
        domain=args.domain,
    )
    _print_summary(summary)
    return 0


def cmd_campaign_status(args) -> int:
    from rockbounce.dataset import Store

    summary = Store.open(args.store).summary(workers=args.workers)
    if args.json:
        _print_json(summary)
    else:
        _print_summary(summary)
    return 0


def _print_summary(summary: dict) -> None:
    for key, value in summary.items():
        print(f"{key:>24}: {value}")


def cmd_export(args) -> int:
    from rockbounce.dataset import export_netcdf

    export_netcdf(args.store, args.output, command=" ".join(sys.argv), overwrite=args.overwrite)
    print(f"wrote {args.output}")
    return 0


DEFAULT_MODEL_HINT = "rockbounce/data/model.nc"


def _per_output(option: str, spec: str, outputs: tuple[str, ...], word: str, parse, constraint: str, covered=()):
    """``option``'s VALUE, or [VALUE,]OUTPUT=VALUE,... (VALUE spelt ``word`` in messages): the plain
    value alone, or each output's (the plain one for the outputs not named, but those of ``covered``,
    which another option sets).  ``parse(text)``: the value, or None where it breaks ``constraint``.
    ParameterError naming the option and what it allows, or the outputs left without a value."""
    default, of = None, {}
    for item in spec.split(","):
        output, _, text = item.rpartition("=")
        value = parse(text)
        if value is None:
            raise ParameterError(option, spec, f"{word} or OUTPUT={word} items, {word} {constraint}")
        if not output:
            default = value
        elif output in outputs:
            of[output] = value
        else:
            raise ParameterError(option, spec, f"OUTPUT={word} items, OUTPUT one of {list(outputs)}")
    if not of:
        return default
    unnamed = [output for output in outputs if output not in of and output not in covered]
    if unnamed and default is None:
        raise ParameterError(option, spec, f"a plain {word} for the outputs not named ({unnamed})")
    return {output: of.get(output, default) for output in outputs if output in of or output not in covered}


def _inducing_points(spec: str, outputs: tuple[str, ...], covered: tuple[str, ...]) -> int | dict[str, int]:
    """``--inducing-points``' M, or [M,]OUTPUT=M,...: each output's number of inducing impacts (the plain
    M for the outputs not named, but those of ``covered``, which ``--auxiliary-inducing-points``
    sets), as ``fit``'s ``inducing_points``; ParameterError naming an item that is not a positive
    integer or an output being trained."""

    def count(text: str) -> int | None:
        return int(text) if text.isdigit() and int(text) >= 1 else None

    return _per_output("--inducing-points", spec, outputs, "M", count, "an integer >= 1", covered)


def _band_inputs(spec: str, input_names, outputs: tuple[str, ...]) -> str | dict[str, str]:
    """``--calibrate-along``'s INPUT, or [INPUT,]OUTPUT=INPUT,...: every output's band input (a plain
    INPUT for the outputs not named), as ``fit``'s ``calibrate_along``; ParameterError naming what is
    not an input or an output, or the outputs left without one."""
    from rockbounce.surrogate.calibration import BAND_QUANTITIES

    allowed = list(input_names) + list(BAND_QUANTITIES)
    return _per_output(
        "--calibrate-along", spec, outputs, "INPUT", lambda text: text if text in allowed else None, f"one of {allowed}"
    )


def cmd_train(args) -> int:
    from rockbounce.surrogate import fit
    from rockbounce.surrogate.artifact import AUXILIARY_OUTPUTS
    from rockbounce.surrogate.process import replicate_groups
    from rockbounce.surrogate.training import merged_provenance, read_campaigns

    x, y, provenances = read_campaigns(args.campaign, normal=args.normal, spin=args.spin)
    provenance = merged_provenance(provenances)
    if len(x) == 0:
        raise ParameterError("campaign", " ".join(args.campaign), "campaigns with at least one run of status ok")
    if args.calibrate_along is not None and not args.calibrate_intervals:
        raise ParameterError("--calibrate-along", args.calibrate_along, "given with --calibrate-intervals only")
    inducing_points = None
    if args.inducing_points is not None:
        covered = AUXILIARY_OUTPUTS if args.auxiliary_inducing_points else ()
        inducing_points = _inducing_points(args.inducing_points, tuple(y), covered)
    along = None
    if args.calibrate_intervals:
        from rockbounce.surrogate.calibration import MIN_BAND_RESIDUALS, MIN_RESIDUALS

        if args.calibrate_along is not None:
            along = _band_inputs(args.calibrate_along, provenance["input_names"], tuple(y))
        needed = MIN_RESIDUALS if args.calibrate_along is None else 2 * MIN_BAND_RESIDUALS  # two bands at least
        if len(x) < needed:  # before the fit: the tails' quantiles need that many residuals
            raise ParameterError(
                "--calibrate-intervals", f"{len(x)} ok runs", f"a campaign of at least {needed} ok runs"
            )
    model = fit(
        x,
        y,
        kernel=args.kernel,
        restarts=args.restarts,
        seed=args.seed,
        auxiliary_runs=args.auxiliary_runs,
        inducing_points=inducing_points,
        auxiliary_inducing_points=args.auxiliary_inducing_points,
        hyperparameter_runs=args.hyperparameter_runs,
        calibrate_intervals=args.calibrate_intervals,
        calibrate_along=along,
        provenance=provenance,
        input_names=provenance["input_names"],
    )
    model.save(args.output)
    distinct = len(replicate_groups(x)[0])
    print(
        f"trained on {len(x)} ok runs ({distinct} distinct impacts) of {provenance['runs_total']} "
        f"(excluded by status: {provenance['runs_excluded_by_status']}); wrote {args.output}"
    )
    return 0


def cmd_validate(args) -> int:
    from pathlib import Path

    from rockbounce.api.query import SHIPPED_MODELS, default_model_path, resolve_model, shipped_model_path
    from rockbounce.surrogate import validate
    from rockbounce.surrogate.training import read_campaigns

    if args.model in SHIPPED_MODELS:
        model_path = shipped_model_path(args.model)
    else:
        model_path = args.model or default_model_path()
    model = resolve_model(model_path)
    holdout_paths = args.holdout
    if holdout_paths is None and args.model is None:
        # the shipped held-out campaigns live in a source checkout's data/, not in an installed package
        holdout_paths = [str(Path(__file__).resolve().parent.parent / path) for path in SHIPPED_HOLDOUTS]
        missing = [path for path in holdout_paths if not Path(path).exists()]
        if missing:
            raise FileNotFoundError(
                f"the shipped held-out campaigns are in a source checkout's data/ (not found: "
                f"{missing[0]}): pass --holdout CAMPAIGN, or run from the repository"
            )
    xh = yh = None
    if holdout_paths:
        xh, yh, _ = read_campaigns(holdout_paths, normal=model.normal_output, spin=model.spin_output)
    # k-fold on the model's own training runs, which the model file holds.
    report = validate(model, model.inputs, model.training_outputs, xh, yh, k=args.k)
    if args.json:
        _print_json(report)
        return 0
    print(f"model {model_path}: {report['n_train']} training runs, {report['n_holdout']} held-out runs")
    for section in ("holdout", "kfold"):
        for name, scores in report.get(section, {}).items():
            print(f"  {section:>8} {name:>16}: " + "  ".join(f"{k} {v:.4g}" for k, v in scores.items()))
    for baseline, outputs in report.get("baselines", {}).items():
        for name, scores in outputs.items():
            print(f"  {baseline:>8} {name:>16}: " + "  ".join(f"{k} {v:.4g}" for k, v in scores.items()))
    return 0


def _read_impacts(path: str) -> dict:
    """Impact columns (radius, velocity, angle, omega) of a CSV (header row) or NetCDF file."""
    from rockbounce.space import INPUT_NAMES

    if path.endswith(".nc"):
        import xarray as xr

        with xr.open_dataset(path) as ds:
            missing = [name for name in INPUT_NAMES if name not in ds]
            columns = {name: ds[name].values.astype(float) for name in INPUT_NAMES if name in ds}
    else:
        import numpy as np

        table = np.genfromtxt(path, delimiter=",", names=True, dtype=float, encoding="utf-8")
        names = table.dtype.names or ()
        missing = [name for name in INPUT_NAMES if name not in names]
        columns = {name: np.atleast_1d(table[name]) for name in INPUT_NAMES if name in names}
    if missing:
        raise ParameterError("input", path, f"a file with the columns {list(INPUT_NAMES)} (missing {missing})")
    return columns


def _write_predictions(path: str, columns: dict, prediction) -> None:
    import numpy as np

    fields = {**columns, **{name: np.asarray(prediction[name]) for name in prediction}}
    if path.endswith(".nc"):
        import xarray as xr

        from rockbounce.space import DOMAIN, OUTPUTS

        ds = xr.Dataset({name: ("impact", np.asarray(values)) for name, values in fields.items()})
        for name in ds.data_vars:
            base = name.removesuffix("_std")
            meta = DOMAIN.get(base) or OUTPUTS.get(base)
            if meta is not None and name != "in_domain":
                ds[name].attrs["units"] = meta.units
                ds[name].attrs["long_name"] = meta.long_name + (
                    " (standard deviation)" if name.endswith("_std") else ""
                )
        ds.attrs["Conventions"] = "CF-1.8"
        ds.to_netcdf(path, engine="h5netcdf")
    else:
        names = list(fields)
        table = np.column_stack([np.asarray(fields[name], dtype=float) for name in names])
        np.savetxt(path, table, delimiter=",", header=",".join(names), comments="", fmt="%.9g")


def cmd_predict(args) -> int:
    import rockbounce

    if args.input:
        if not args.output:
            raise ParameterError("output", None, "an output file (.csv or .nc) with --input")
        columns = _read_impacts(args.input)
        prediction = rockbounce.predict(
            columns["radius"],
            columns["velocity"],
            columns["angle"],
            columns["omega"],
            model=args.model,
            strict=args.strict,
            **_properties(args),
        )
        _write_predictions(args.output, columns, prediction)
        print(
            f"wrote {len(columns['radius'])} predictions to {args.output} "
            f"({int((~prediction['in_domain']).sum())} outside the training domain)"
        )
        return 0
    for name in ("radius", "velocity", "angle"):
        if getattr(args, name) is None:
            raise ParameterError(name, None, "a number (or give --input FILE)")
    prediction = rockbounce.predict(
        args.radius, args.velocity, args.angle, args.omega, model=args.model, strict=args.strict, **_properties(args)
    )
    values = {name: float(prediction[name]) if name != "in_domain" else bool(prediction[name]) for name in prediction}
    if args.json:
        _print_json(values)
    else:
        from rockbounce.api.query import PREDICTED_OUTPUTS

        for name in PREDICTED_OUTPUTS:
            if name in values:
                print(f"  {name:>18} = {values[name]:.4g} ± {values.get(name + '_std', float('nan')):.2g}")
        print(f"  {'in_domain':>18} = {values['in_domain']}")
    return 0


def _properties(args) -> dict:
    """The embankment properties given on the command line (None: the thesis' calibration)."""
    from rockbounce.space import KEPT_PROPERTIES

    return {name: getattr(args, name) for name in KEPT_PROPERTIES}


def cmd_report(args) -> int:
    from rockbounce.report import run

    return run(args)


def _integer_at_least(minimum: int):
    """An argparse type: an integer >= ``minimum``, or a message saying so."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer >= {minimum}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{value} is not an integer >= {minimum}")
        return value

    return parse


_positive_int = _integer_at_least(1)
_non_negative_int = _integer_at_least(0)


def cmd_sensitivity(args) -> int:
    from rockbounce.api.query import resolve_model
    from rockbounce.api.sensitivity import sobol_indices
    from rockbounce.sampler import parse_range
    from rockbounce.space import domain_of

    model = resolve_model(args.model)
    ranges = dict(parse_range(text, domain_of(model.input_names)) for text in args.range)
    result = sobol_indices(model, ranges=ranges, samples=args.samples, seed=args.seed)
    if args.json:
        _print_json(result)
        return 0
    print(
        "Sobol indices on the surrogate, inputs uniform in "
        + ", ".join(f"{name} {low:g}..{high:g}" for name, (low, high) in result["ranges"].items())
        + f" (Rt: angle {result['rt_angle_range'][0]:g}..{result['rt_angle_range'][1]:g});"
        f" {result['confidence']:.0%} bootstrap intervals"
    )
    for output, indices in result["indices"].items():
        print(f"  {output}")
        for name in indices["S1"]:
            print(
                f"    {name:>23}: first order {indices['S1'][name]:6.3f} [{indices['S1_low'][name]:6.3f}, "
                f"{indices['S1_high'][name]:6.3f}]   total {indices['ST'][name]:6.3f} "
                f"[{indices['ST_low'][name]:6.3f}, {indices['ST_high'][name]:6.3f}]"
            )
    return 0


def build_parser() -> argparse.ArgumentParser:
    from rockbounce.runner import DEFAULT_LEVEL, LEVELS
    from rockbounce.space import EMBANKMENT, KEPT_PROPERTIES

    parser = argparse.ArgumentParser(prog="rockbounce", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)

    sim = commands.add_parser("simulate", help="run one YADE impact")
    sim.add_argument("--radius", type=float, required=True, help="block radius [m]")
    sim.add_argument("--velocity", type=float, required=True, help="incident speed [m/s]")
    sim.add_argument("--angle", type=float, required=True, help="angle between trajectory and face [deg], 90 = normal")
    sim.add_argument("--omega", type=float, default=0.0, help="incident spin [rad/s], > 0 rolls toward +t")
    sim.add_argument("--density", type=float, default=DEFAULT_DENSITY, help="block density [kg/m3]")
    sim.add_argument("--support", choices=SUPPORT_LAWS, default="elastoplastic")
    sim.add_argument("--no-pfacets", action="store_true", help="membrane without PFacets")
    sim.add_argument("--fidelity", choices=sorted(LEVELS), default=DEFAULT_LEVEL)
    sim.add_argument(
        "--embankment",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="an embankment property in its units (rockbounce.space.EMBANKMENT), e.g. facing_friction=30",
    )
    sim.add_argument("--dt-factor", type=float, default=1.0, help="scale the level's time step")
    sim.add_argument("--timeout", type=float, default=3600.0, help="wall-clock limit [s]")
    sim.add_argument("--threads", type=int, default=1, help="OpenMP threads inside YADE")
    sim.add_argument("--json", action="store_true", help="print the full result as JSON")
    sim.set_defaults(handler=cmd_simulate)

    campaign = commands.add_parser("campaign", help="Latin-hypercube campaigns of YADE impacts")
    campaign_commands = campaign.add_subparsers(dest="campaign_command", required=True)
    run = campaign_commands.add_parser("run", help="create or resume a campaign")
    run.add_argument("--store", required=True, help="the campaign's HDF5 store (created if missing)")
    run.add_argument("--n", type=_positive_int, help="design size of a new campaign")
    run.add_argument("--seed", type=int, help="seed of the Latin hypercube of a new campaign")
    run.add_argument("--extend", type=_positive_int, help="add N space-filling points to an existing campaign")
    run.add_argument(
        "--adaptive",
        action="store_true",
        help="with --extend: the N points that most reduce the integrated predictive variance of GPs "
        "fitted on the campaign's ok runs (IMSE), instead of space-filling ones",
    )
    run.add_argument(
        "--domain",
        choices=("thesis", "embankment"),
        help="parameters a new campaign varies: the thesis' impact box (default) or the impacts "
        "trajectory codes send with the embankment's properties (rockbounce.space.EMBANKMENT_DOMAIN)",
    )
    run.add_argument("--fix", action="append", default=[], metavar="NAME=VALUE", help="pin a parameter")
    run.add_argument("--range", action="append", default=[], metavar="NAME=LOW:HIGH", help="narrow a range")
    run.add_argument("--fidelity", choices=sorted(LEVELS), help=f"default {DEFAULT_LEVEL} for a new campaign")
    run.add_argument(
        "--dt-safety",
        type=float,
        metavar="F",
        help=f"fraction of the critical time step for every impact instead of the level's "
        f"({DEFAULT_LEVEL}: {LEVELS[DEFAULT_LEVEL]['dt_safety']:g}, {LEVELS[DEFAULT_LEVEL]['slow_dt_safety']:g} "
        f"below {LEVELS[DEFAULT_LEVEL]['slow_speed']:g} m/s); recorded with a new campaign, and must match on an "
        "existing one",
    )
    run.add_argument("--support", choices=SUPPORT_LAWS, default="elastoplastic")
    run.add_argument("--no-pfacets", action="store_true")
    run.add_argument("--density", type=float, default=DEFAULT_DENSITY, help="block density [kg/m3]")
    run.add_argument("--workers", type=_positive_int, help="runs at once (default: one per core)")
    run.add_argument("--scheduler", help="address of a Dask scheduler, e.g. tcp://host:8786")
    run.add_argument("--retry-failed", action="store_true", help="run failed runs again")
    run.add_argument("--timeout", type=float, default=3600.0, help="wall-clock limit of one run [s]")
    run.add_argument("--quiet", action="store_true", help="no progress line")
    run.set_defaults(handler=cmd_campaign_run)
    status = campaign_commands.add_parser("status", help="counts by status, CPU time, ETA")
    status.add_argument("store")
    status.add_argument("--workers", type=_positive_int, default=1, help="workers assumed for the ETA")
    status.add_argument("--json", action="store_true")
    status.set_defaults(handler=cmd_campaign_status)

    export = commands.add_parser("export", help="write a store as CF-1.8 NetCDF-4")
    export.add_argument("store")
    export.add_argument("output")
    export.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    export.set_defaults(handler=cmd_export)

    train = commands.add_parser("train", help="fit the GP surrogate on a campaign's ok runs")
    train.add_argument(
        "campaign",
        nargs="+",
        help="campaign stores (.h5) or NetCDF exports, pooled; runs at identical inputs are replicates",
    )
    train.add_argument("-o", "--output", default="model.nc", help="the model file to write")
    train.add_argument("--kernel", choices=("matern52", "se"), default="matern52")
    train.add_argument("--restarts", type=_positive_int, default=3, help="optimiser starts per output")
    train.add_argument("--seed", type=int, default=0)
    train.add_argument(
        "--auxiliary-runs",
        type=_positive_int,
        default=None,
        metavar="N",
        help="train omega_out, force_max, penetration_max and contact_duration on a space-filling "
        "subset of at most N impacts (a query of every output then reads less); default: all",
    )
    train.add_argument(
        "--inducing-points",
        default=None,
        metavar="M|[M,]OUTPUT=M,...",
        help="a sparse GP through M space-filling inducing impacts for each output trained on more "
        "(a query then costs the same however large the campaign), or each named OUTPUT its own M; "
        "default: exact GPs",
    )
    train.add_argument(
        "--auxiliary-inducing-points",
        type=_positive_int,
        default=None,
        metavar="M",
        help="the same for the spin, force_max, penetration_max and contact_duration (a query of every "
        "output with its std then reads less); default: --inducing-points",
    )
    train.add_argument(
        "--hyperparameter-runs",
        type=_positive_int,
        default=None,
        metavar="H",
        help="with --inducing-points: each sparse GP's hyperparameters from the exact GP on a space-filling "
        "subset of at most H of its impacts, its posterior on all of them; default: the sparse GP's own "
        "evidence bound on all runs",
    )
    train.add_argument(
        "--normal",
        choices=NORMAL_OUTPUTS,
        default="Rn",
        help="what the normal GP learns: Rn, or vn_out/|v_in| with Rn = vn_out_ratio / sin(angle) derived "
        "(bounded and smooth at grazing incidence, where Rn divides by a small normal speed)",
    )
    train.add_argument(
        "--spin",
        choices=SPIN_OUTPUTS,
        default="omega_out",
        help="what the spin GP learns: omega_out [rad/s], or spin_out_ratio = omega_out R / |v_in| (the "
        "rebound spin relative to rolling, of order one everywhere) with omega_out derived",
    )
    train.add_argument(
        "--calibrate-intervals",
        action="store_true",
        help="intervals and draws that follow the shape of each output's out-of-fold residuals (the "
        "simulator's heavy tails) instead of a Gaussian; the mean and std stay the GP's",
    )
    train.add_argument(
        "--calibrate-along",
        metavar="INPUT[,OUTPUT=INPUT...]",
        help="with --calibrate-intervals: that shape in equal-count bands of this input (e.g. velocity: "
        "slow impacts scatter most), interpolated between them; OUTPUT=INPUT bands that output along "
        "its own, an input or normal_speed = |v_in| sin(angle) (e.g. velocity,Rn=normal_speed: Rn scatters "
        "most at low normal speeds)",
    )
    train.set_defaults(handler=cmd_train)

    valid = commands.add_parser("validate", help="k-fold and held-out scores against two baselines")
    valid.add_argument(
        "model", nargs="?", help=f"model file or shipped model name (default: the shipped {DEFAULT_MODEL_HINT})"
    )
    valid.add_argument(
        "--holdout",
        action="append",
        metavar="CAMPAIGN",
        help="held-out campaign; repeat to pool several (default with the shipped model: "
        f"{' and '.join(SHIPPED_HOLDOUTS)})",
    )
    valid.add_argument(
        "-k",
        type=_non_negative_int,
        default=5,
        help="folds (0: no k-fold, with --holdout: k refits of a large model take long)",
    )
    valid.add_argument("--json", action="store_true")
    valid.set_defaults(handler=cmd_validate)

    pred = commands.add_parser("predict", help="rebound coefficients from the surrogate")
    pred.add_argument("--radius", type=float, help="block radius [m]")
    pred.add_argument("--velocity", type=float, help="incident speed [m/s]")
    pred.add_argument("--angle", type=float, help="angle between trajectory and face [deg], 90 = normal")
    pred.add_argument("--omega", type=float, default=0.0, help="incident spin [rad/s]")
    pred.add_argument(
        "--model",
        help=f"model file or shipped model name (thesis, embankment; default: the shipped {DEFAULT_MODEL_HINT})",
    )
    for name in KEPT_PROPERTIES:
        pred.add_argument(
            f"--{name.replace('_', '-')}",
            dest=name,
            type=float,
            help=f"{EMBANKMENT[name].long_name} [{EMBANKMENT[name].units}] (default: the thesis' "
            f"{EMBANKMENT[name].default:g}; a model of the embankment domain takes others)",
        )
    pred.add_argument("--strict", action="store_true", help="refuse impacts outside the training domain")
    pred.add_argument("--input", help="batch: a .csv (header radius,velocity,angle,omega) or .nc file")
    pred.add_argument("--output", help="batch: where to write the predictions (.csv or .nc)")
    pred.add_argument("--json", action="store_true")
    pred.set_defaults(handler=cmd_predict)
    sens = commands.add_parser("sensitivity", help="first-order and total Sobol indices of Rn, Rt and RTE")
    sens.add_argument(
        "--model",
        help=f"model file or shipped model name (thesis, embankment; default: the shipped {DEFAULT_MODEL_HINT})",
    )
    sens.add_argument(
        "--range",
        action="append",
        default=[],
        metavar="NAME=LOW:HIGH",
        help="narrow an input's range (repeat for several)",
    )
    sens.add_argument(
        "--samples",
        type=_positive_int,
        default=4096,
        help="base points, a power of 2 (the surrogate is queried samples x 6 times per output)",
    )
    sens.add_argument("--seed", type=int, default=0)
    sens.add_argument("--json", action="store_true")
    sens.set_defaults(handler=cmd_sensitivity)
    from rockbounce.report import add_arguments as add_report_arguments

    report = commands.add_parser("report", help="figures and a Markdown page of the benchmarks and validation")
    add_report_arguments(report)
    report.set_defaults(handler=cmd_report)
    return parser


def _store_errors() -> tuple:
    from rockbounce.dataset import NotAStoreError, StoreLockedError

    return (NotAStoreError, StoreLockedError)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except ParameterError as error:
        print(f"rockbounce {args.command}: {error}", file=sys.stderr)
        return 2
    except (FileExistsError, FileNotFoundError) as error:
        print(f"rockbounce {args.command}: {error}", file=sys.stderr)
        return 2
    except _store_errors() as error:
        print(f"rockbounce {args.command}: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
