"""A campaign: Latin-hypercube design -> parallel YADE runs -> crash-safe store.

The design is written to the store before any run starts; the launcher is the
only writer and records each result as it arrives, so an interrupted campaign
resumes from its store: finished runs are never re-run, failed ones only when
asked (``retry_failed``).
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

from rockbounce.dataset import Store
from rockbounce.runner import DEFAULT_LEVEL, level_settings
from rockbounce.runner.fidelity import recorded_settings
from rockbounce.runner.pool import default_workers, run_impacts
from rockbounce.sampler import (
    extend_design,
    imse_batch,
    latin_hypercube,
    narrow_space,
    space_from_dict,
    space_to_dict,
    uniform_points,
)
from rockbounce.space import CAMPAIGN_DOMAINS, DEFAULT_DENSITY, DOMAIN, OUTPUTS, SUPPORT_LAWS, ParameterError, domain_of

PROVENANCE_KEYS = ("yade_version", "rockbounce_version", "fidelity", "host", "start_time")
# An adaptive batch: the GPs whose integrated variance it reduces, how many candidate points of the
# extension's space it chooses from, and how many points of the campaign's space integrate it.
ADAPTIVE_OUTPUTS = ("Rn", "vt_out_ratio", "RTE")
ADAPTIVE_CANDIDATES = 1024
ADAPTIVE_INTEGRATION = 512
ADAPTIVE_MIN_RUNS = 4


def record_of(result) -> dict:
    """The store's record of one ImpactResult: outputs, status, message, provenance."""
    record = {name: result.outputs.get(name, math.nan) for name in OUTPUTS}
    record.update(status=result.status, message=result.message, stderr_tail=result.stderr_tail)
    record.update({key: result.provenance.get(key, "") for key in PROVENANCE_KEYS})
    return record


def campaign_settings(
    fidelity: str, support: str, pfacets: bool, density: float, space: dict, overrides: dict | None = None
) -> dict:
    """The fixed settings recorded with a campaign (all runs share them); ``overrides``
    change settings of the fidelity level (``simulate``'s ``fidelity_overrides``)."""
    if support not in SUPPORT_LAWS:
        raise ParameterError("support", support, f"one of {list(SUPPORT_LAWS)}")
    return {
        "fidelity": fidelity,
        "fidelity_settings": level_settings(fidelity, **(overrides or {})),
        "fidelity_overrides": dict(overrides or {}),
        "support": support,
        "pfacets": bool(pfacets),
        "density": float(density),
        "space": space_to_dict(space),
    }


def recorded_overrides(settings: dict) -> dict:
    """Overrides that turn the campaign's level, as it is defined today, into the settings the
    campaign recorded: a store resumes with the numerics it started with even after its level
    changed (``lean`` halved its dt_safety once, then became the graded membrane). A setting
    added or removed since is read as ``fidelity.recorded_settings`` says."""
    current = level_settings(settings["fidelity"])
    recorded = recorded_settings(settings.get("fidelity_settings") or {})
    overrides = dict(settings.get("fidelity_overrides") or {})
    overrides.update({key: value for key, value in recorded.items() if key in current and current[key] != value})
    return overrides


class Progress:
    """One status line on stderr: done / failed / running and an ETA."""

    def __init__(self, total: int, stream=sys.stderr):
        self.total, self.stream = total, stream
        self.done = self.failed = self.running = 0
        self.started = time.monotonic()

    def start(self, _run) -> None:
        self.running += 1
        self.show()

    def finish(self, ok: bool) -> None:
        self.running -= 1
        self.done += ok
        self.failed += not ok
        self.show()

    def show(self) -> None:
        finished = self.done + self.failed
        elapsed = time.monotonic() - self.started
        eta = elapsed / finished * (self.total - finished) if finished else math.nan
        eta_text = "--" if math.isnan(eta) else time.strftime("%H:%M:%S", time.gmtime(eta))
        self.stream.write(
            f"\r[{finished}/{self.total}] ok {self.done}  failed {self.failed}  running {self.running}  ETA {eta_text} "
        )
        self.stream.flush()


def extension_space(campaign_space: dict, fix: dict | None, ranges: dict | None) -> dict:
    """The space an extension samples: the campaign's, with ``fix``/``ranges`` narrowing it.

    A pinned value or range must lie inside the campaign's own range (ParameterError naming it).
    """
    narrowed = narrow_space(fix, ranges, domain_of(campaign_space))
    space = dict(campaign_space)
    for name in [*(fix or {}), *(ranges or {})]:
        inner, outer = narrowed[name], campaign_space[name]
        if not outer.low <= inner.low <= inner.high <= outer.high:
            raise ParameterError(name, (inner.low, inner.high), f"inside the campaign's range {outer.describe()}")
        space[name] = inner
    return space


def adaptive_points(store: Store, size: int, space: dict, campaign_space: dict, seed: int) -> np.ndarray:
    """The ``size`` points of ``space`` that most reduce the integrated predictive variance over
    ``campaign_space`` of GPs of ``ADAPTIVE_OUTPUTS`` fitted on the store's ok runs (each GP's
    variance relative to its prior's, summed; ``sampler.imse_batch``), shape ``(size, 4)``.
    The surrogate is the thesis domain's: an embankment campaign extends space-filling only."""
    from rockbounce.surrogate.fitting import fit  # the train extra: JAX

    if store.parameters != tuple(DOMAIN):
        raise ParameterError(
            "adaptive",
            True,
            f"a campaign of the thesis domain {list(DOMAIN)} (this one varies {list(store.parameters)})",
        )
    dataset = store.dataset()
    ok = dataset["status"].values.astype(str) == "ok"
    if ok.sum() < ADAPTIVE_MIN_RUNS:
        raise ParameterError("adaptive", int(ok.sum()), f"a campaign with >= {ADAPTIVE_MIN_RUNS} ok runs to learn from")
    X = np.column_stack([dataset[name].values[ok] for name in store.parameters])
    Y = {name: dataset[name].values[ok] for name in ADAPTIVE_OUTPUTS}
    model = fit(X, Y, restarts=1, seed=seed)
    candidates = uniform_points(ADAPTIVE_CANDIDATES, space, seed)
    integration = uniform_points(ADAPTIVE_INTEGRATION, campaign_space, seed + 1)
    unit = model.scale_inputs(np.vstack([integration, candidates]))
    covariance, noise = 0.0, 0.0
    for name in ADAPTIVE_OUTPUTS:
        process, transform = model.processes[name], model.transforms[name]
        prior = process.hyperparameters.amplitude**2
        covariance = covariance + process.posterior_covariance(unit, unit) / prior
        y = Y[name][model.trained[name]]
        noise += float(np.mean(process.hyperparameters.noise_variance(transform.noise_gradient(y)))) / prior
    return candidates[imse_batch(covariance, len(integration), noise / len(ADAPTIVE_OUTPUTS), size)]


def space_filling_points(store: Store, size: int, space: dict, campaign_space: dict, seed: int) -> np.ndarray:
    """The ``size`` points of ``space`` that extend the store's design space-fillingly
    (``sampler.extend_design``); ``campaign_space`` is the adaptive proposal's, unused here."""
    return extend_design(store.design, size, space, seed)


# How an extension proposes its points, by the method the store records for the batch
# (``dataset.store.DESIGN_METHODS``): each takes (store, size, space, campaign_space, seed).
PROPOSALS = {"lhs": space_filling_points, "adaptive-imse": adaptive_points}


def run_campaign(
    store_path,
    *,
    n: int | None = None,
    seed: int | None = None,
    fix: dict | None = None,
    ranges: dict | None = None,
    fidelity: str | None = None,
    support: str = "elastoplastic",
    pfacets: bool = True,
    density: float = DEFAULT_DENSITY,
    workers: int | None = None,
    scheduler: str | None = None,
    retry_failed: bool = False,
    extend: int | None = None,
    timeout: float = 3600.0,
    progress: bool = True,
    fidelity_overrides: dict | None = None,
    adaptive: bool = False,
    domain: str | None = None,
) -> dict:
    """Create or resume the campaign in ``store_path`` and run what is left of it: the
    ``rockbounce campaign run`` command, one call of each of the loop's steps — ``open_campaign``
    (the store: created, or opened and checked against what is asked), ``extend_campaign`` (the
    design: ``extend`` more points, space-filling or ``adaptive``, in the campaign's space narrowed
    by ``fix``/``ranges``) and ``run_pending`` (the evaluation).  Returns the store's summary.
    """
    if adaptive and not extend:
        raise ParameterError("adaptive", adaptive, "only with --extend N (an adaptive batch extends a campaign)")
    store = open_campaign(
        store_path,
        n=n,
        seed=seed,
        fix=fix,
        ranges=ranges,
        fidelity=fidelity,
        support=support,
        pfacets=pfacets,
        density=density,
        fidelity_overrides=fidelity_overrides,
        domain=domain,
        extending=bool(extend),
    )
    with store.writer():
        if extend:
            extend_campaign(store, extend, fix=fix, ranges=ranges, adaptive=adaptive)
        run_pending(
            store, workers=workers, scheduler=scheduler, retry_failed=retry_failed, timeout=timeout, progress=progress
        )
    return store.summary(workers=workers or (1 if scheduler else default_workers()))


def open_campaign(
    store_path,
    *,
    n: int | None = None,
    seed: int | None = None,
    fix: dict | None = None,
    ranges: dict | None = None,
    fidelity: str | None = None,
    support: str = "elastoplastic",
    pfacets: bool = True,
    density: float = DEFAULT_DENSITY,
    fidelity_overrides: dict | None = None,
    domain: str | None = None,
    extending: bool = False,
) -> Store:
    """The campaign's store: a new one (``n`` points of a Latin hypercube of ``seed`` over the
    ``space.CAMPAIGN_DOMAINS`` entry ``domain``, default ``"thesis"``, narrowed by ``fix``/``ranges``,
    at the level ``fidelity`` with ``fidelity_overrides``, e.g. ``{"dt_safety": 0.0625}``, recorded
    with it), or the existing one, whose design and settings stand: a different fidelity, overrides,
    domain, size or (unless ``extending``: an extension narrows its batch) space is refused rather
    than mixed in."""
    path = Path(store_path)
    if domain is not None and domain not in CAMPAIGN_DOMAINS:
        raise ParameterError("domain", domain, f"one of {list(CAMPAIGN_DOMAINS)}")
    if not path.exists():
        if n is None or seed is None:
            raise ParameterError("n", n, f"an integer >= 1 together with --seed to create {path}")
        space = narrow_space(fix, ranges, CAMPAIGN_DOMAINS[domain or "thesis"])
        settings = campaign_settings(fidelity or DEFAULT_LEVEL, support, pfacets, density, space, fidelity_overrides)
        design = latin_hypercube(n, space, seed)
        return Store.create(path, design, settings=settings, seed=seed, space=space, parameters=tuple(space))
    store = Store.open(path)
    settings = store.settings
    if fidelity is not None and fidelity != settings["fidelity"]:
        raise ParameterError("fidelity", fidelity, f"{settings['fidelity']!r}, the fidelity of {path}")
    recorded = settings.get("fidelity_overrides") or {}
    # the same scene asked again: overrides compared by what they make of the level
    level = settings["fidelity"]
    if fidelity_overrides is not None and level_settings(level, **fidelity_overrides) != level_settings(
        level, **recorded
    ):
        raise ParameterError("fidelity_overrides", fidelity_overrides, f"{recorded}, the overrides of {path}")
    if n is not None and n != len(store) and not extending:
        raise ParameterError("n", n, f"{len(store)} (the size of {path}) or use --extend")
    campaign_space = space_from_dict(settings["space"])
    if domain is not None and tuple(CAMPAIGN_DOMAINS[domain]) != tuple(campaign_space):
        raise ParameterError("domain", domain, f"the domain of {path} (its parameters: {list(campaign_space)})")
    if (fix or ranges) and not extending:  # an extension narrows its own batch, not the campaign
        asked = space_to_dict(narrow_space(fix, ranges, domain_of(campaign_space)))
        differing = [name for name in campaign_space if asked[name] != settings["space"][name]]
        if differing:
            raise ParameterError(
                differing[0],
                asked[differing[0]],
                f"{settings['space'][differing[0]]}, the range of {path}, or use --extend",
            )
    return store


def extend_campaign(store: Store, size: int, *, fix=None, ranges=None, adaptive: bool = False) -> None:
    """Add ``size`` points to the design of ``store`` (open for writing), in its space narrowed by
    ``fix``/``ranges`` (``extension_space``): a space-filling batch, or with ``adaptive`` the batch
    that most reduces the integrated variance of GPs fitted on its ok runs (``PROPOSALS``); the
    store records the batch's seed, space and method (``design_methods``)."""
    campaign_space = space_from_dict(store.settings["space"])
    new_space = extension_space(campaign_space, fix, ranges)
    existing_seeds = [s for s in store.design_seeds if s is not None]
    new_seed = (max(existing_seeds) + 1) if existing_seeds else 0
    method = "adaptive-imse" if adaptive else "lhs"
    points = PROPOSALS[method](store, size, new_space, campaign_space, new_seed)
    store.extend(points, seed=new_seed, space=new_space, method=method)


def run_pending(
    store: Store,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    retry_failed: bool = False,
    timeout: float = 3600.0,
    progress: bool = True,
) -> None:
    """Run the pending impacts of ``store`` (open for writing; with ``retry_failed`` the failed ones
    too) with its recorded settings, on ``workers`` local slots or a Dask ``scheduler``
    (``runner.run_impacts``), recording each as it finishes; ``timeout`` (s) per impact."""
    settings = store.settings
    options = dict(
        density=settings["density"],
        support=settings["support"],
        pfacets=settings["pfacets"],
        fidelity=settings["fidelity"],
        fidelity_overrides=recorded_overrides(settings) or None,
        timeout=timeout,
        reuse_process=True,
    )  # one YADE start-up per worker thread, not per impact
    todo = store.pending(retry_failed=retry_failed)
    design = store.design
    points = ((run, dict(zip(store.parameters, map(float, design[run])))) for run in todo)
    bar = Progress(len(todo)) if progress else None
    for run, result in run_impacts(
        points, options, workers=workers, scheduler=scheduler, on_start=bar.start if bar else None
    ):
        store.record(run, record_of(result))
        if bar:
            bar.finish(result.status == "ok")
    if bar:
        bar.stream.write("\n")
