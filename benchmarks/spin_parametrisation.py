"""What the outgoing-spin GP should learn: omega_out in rad/s, or omega_out R / |v_in| (relative to rolling).

omega_out spans two orders of magnitude over the embankment domain (it scales with |v_in| / R),
and its sparse GP collapses to its training mean (``auxiliary_inducing.json``). The spin relative
to rolling, omega_out R / |v_in|, is dimensionless and of order one everywhere, as the tangential
ratio vt_out / |v_in| is; omega_out = ratio |v_in| / R is then derived (``fit`` of ``spin_out_ratio``,
``rockbounce train --spin spin_out_ratio``). Both are fitted (sparse GPs
through ``--inducing`` points, seed 0; the ratio's also through ``--auxiliary-inducing``, as
``fit(auxiliary_inducing_points=...)`` would train it) on the training campaign's own split
(``rn_parametrisation.split_parser``: its last ``--test`` ok runs scored; no held-out campaign is
read), with an exact GP of omega_out on 200 space-filling runs beside them; every score is of
omega_out in rad/s as the model answers it (RMSE, Q2, coverage of the model's own intervals),
with the share of its training variance each GP explains.

Run: ``.venv/bin/python benchmarks/spin_parametrisation.py``; writes
``benchmarks/results/spin_parametrisation.json``.
"""

from __future__ import annotations

import time
import warnings

from common import machine, write_json
from rn_parametrisation import split_parser

from rockbounce.surrogate import fit
from rockbounce.surrogate.fitting import model_explained_variance
from rockbounce.surrogate.training import read_campaign
from rockbounce.surrogate.validation import COVERAGE_LEVELS, metrics

EXACT_SUBSET = 200


def main() -> None:
    parser = split_parser(__doc__.splitlines()[0])
    parser.add_argument(
        "--auxiliary-inducing",
        type=int,
        default=200,
        help="the ratio's GP also through this many inducing impacts (fit(auxiliary_inducing_points=...))",
    )
    args = parser.parse_args()
    started = machine()
    x, y, provenance = read_campaign(args.campaign)
    ratio = read_campaign(args.campaign, spin="spin_out_ratio")[1]["spin_out_ratio"]
    input_names = tuple(provenance["input_names"])
    n_train = len(x) - args.test
    train, test = slice(0, n_train), slice(n_train, len(x))
    target = y["omega_out"]
    variants = {  # label: (what the GP learns, its values, fit settings)
        f"omega_out learnt, sparse, M = {args.inducing}": ("omega_out", target, {"inducing_points": args.inducing}),
        **{
            f"omega_out R / |v_in| learnt, sparse, M = {size}": ("spin_out_ratio", ratio, {"inducing_points": size})
            for size in (args.inducing, args.auxiliary_inducing)
        },
        f"omega_out learnt, exact on {EXACT_SUBSET} runs": ("omega_out", target, {"auxiliary_runs": EXACT_SUBSET}),
    }
    rows = {}
    for label, (learnt, values, settings) in variants.items():
        start = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a collapse is scored below
            model = fit(
                x[train], {learnt: values[train]}, restarts=args.restarts, seed=0, input_names=input_names, **settings
            )
        seconds = time.perf_counter() - start
        # omega_out as the model answers it: learnt, or derived from the ratio (times |v_in| / R)
        median, std = model.predict(x[test], ("omega_out",))["omega_out"]
        intervals = model.predict_intervals(x[test], COVERAGE_LEVELS, ("omega_out",))["omega_out"]
        rows[label] = {
            "fit_seconds": seconds,
            "explained_variance": model_explained_variance(model, learnt),
            "scores": metrics(target[test], median, std, intervals),
        }
        scores = rows[label]["scores"]
        print(
            f"{label:40s}: fit {seconds:5.0f} s, explained {rows[label]['explained_variance']:.3f}, "
            f"RMSE {scores['rmse']:.3f} rad/s, Q2 {scores['q2']:.4f}, cov95 {scores['coverage95']:.3f}",
            flush=True,
        )
    write_json(
        "spin_parametrisation.json",
        {
            "machine": started,
            "settings": vars(args),
            "campaign": provenance["campaign"],
            "n_train": n_train,
            "n_test": args.test,
            "variants": rows,
        },
    )


if __name__ == "__main__":
    main()
