"""Does the embankment's rebound model change the answer? One PlatRock scenario, three face models.

The same 2-D and 3-D scenario, with the embankment's uphill face modelled three ways, each run by
PlatRock's own engines:

* ``rockbounce``: the shipped default surrogate (``rockbounce.api.platrock.register``), rebounds
  drawn from its predictive distribution with PlatRock's seeded generator, out-of-domain impacts
  clamped;
* ``rockbounce-embankment``: the same with the shipped ``embankment`` model (its wider domain, the
  facing's properties as inputs) on the thesis' facing, and ``rockbounce-embankment-soft`` on a
  soft, smooth facing (``SOFT_FACING``: the trained ranges' lowest Young's modulus, friction and
  support tension modulus), written on the face's segments and faces (``facing=``);
* ``classical``: PlatRock's Classical with constant R_n, R_t fitted to the shipped training runs
  (their means; Rt where the angle is below 80 deg), no roughness on the face;
* ``bourrier``: PlatRock's Bourrier with (R_t, v_half, phi) fitted to the same runs by least squares
  (``surrogate.baselines.BourrierBaseline``), no roughness on the face.

The slope, toe and ground beyond use PlatRock's Classical (``platrock_terrains.SOIL``) in every
case; only the face differs.  Per scenario and model: the cost of one face impact (the model's
``run``, median), the fraction of blocks that end beyond the crest, the rebound heights after a
face impact (the apex of the outgoing trajectory above the impact point, vz_out^2 / 2g), and (for
rockbounce) the impacts outside the trained domain, by input.  PlatRock's forest table is a
placeholder (``offline_forest_table``): the forest is disabled.

Writes ``results/platrock_embankment.json`` and ``.png``.
Run: ``.venv/bin/python benchmarks/platrock_embankment.py [--rocks-2d 400] [--rocks-3d 60]``
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from common import DATA, machine, write_json
from rockbounce.api import platrock as adapter
from rockbounce.api.platrock_terrains import Embankment, write_profile, write_terrain_3d
from rockbounce.surrogate.baselines import BourrierBaseline
from rockbounce.shipped import SHIPPED_TRAINING
from rockbounce.space import EMBANKMENT_DOMAIN
from rockbounce.surrogate.training import read_campaigns

GRAVITY = 9.8  # m/s2, PlatRock's default
EMBANKMENT = Embankment()
SEED = 2026
# The face models backed by rockbounce: (the shipped model, the facing's properties).
SURROGATES = {
    "rockbounce": (None, None),
    "rockbounce-embankment": ("embankment", None),
    "rockbounce-embankment-soft": (
        "embankment",
        {name: EMBANKMENT_DOMAIN[name].low for name in ("facing_young", "facing_friction", "support_tension_modulus")},
    ),
}
MODELS = (*SURROGATES, "classical", "bourrier")
RT_MAX_ANGLE = 80.0  # degree: above it vt_in ~ 0 and Rt = vt_out / vt_in is noise


def fitted_parameters() -> dict:
    """The constant and Bourrier parameters fitted to the shipped model's training runs."""
    X, Y, _ = read_campaigns([DATA.parent / path for path in SHIPPED_TRAINING])
    angle = X[:, 2]
    rt = Y["vt_out_ratio"] / np.cos(np.radians(angle))
    constant = {"R_n": float(np.nanmean(Y["Rn"])), "R_t": float(np.nanmean(rt[angle < RT_MAX_ANGLE]))}
    bourrier = BourrierBaseline(X, Y).parameters
    return {
        "classical": {**constant, "roughness": 0.0},
        "bourrier": {"R_t": bourrier["R_t"], "v_half": bourrier["v_half"], "phi": bourrier["phi"], "roughness": 0.0},
        "runs": int(len(X)),
    }


def probe(base: type, face: tuple[float, float]) -> type:
    """``base`` with a record of each impact on the uphill face: its cost and the outgoing velocity."""

    class Probed(base):
        records: list = []

        def run(self, rock, element, *arguments):
            centre = element.cog[0] if hasattr(element, "cog") else float(np.mean(np.asarray(element.points)[:, 0]))
            if not face[0] <= centre <= face[1]:
                return super().run(rock, element, *arguments)
            start = time.perf_counter()
            super().run(rock, element, *arguments)
            type(self).records.append((time.perf_counter() - start, np.array(rock.vel, dtype=float)))

    return Probed


def run_scenario(dimension: int, name: str, parameters: dict, rocks: int, directory: Path) -> dict:
    from platrock.Common import BounceModels

    number = adapter.DEFAULT_NUMBER if name in SURROGATES else {"classical": 0, "bourrier": 2}[name]
    face_soil = parameters.get(name)
    surrogate, facing = SURROGATES.get(name, (None, None))
    registered = adapter.register(adapter.DEFAULT_NUMBER, model=surrogate)
    original = BounceModels.number_to_model_correspondance[number]
    probed = probe(registered if name in SURROGATES else original, EMBANKMENT.face)
    probed.records = []
    BounceModels.number_to_model_correspondance[number] = probed
    try:
        if dimension == 2:
            import platrock.TwoD.Objects as objects
            import platrock.TwoD.Simulations as simulations

            terrain = objects.Terrain(
                write_profile(
                    directory / f"{name}.csv",
                    EMBANKMENT,
                    bounce_model_number=number,
                    face_soil=face_soil,
                    facing=facing,
                )
            )
            simulation = simulations.Simulation(
                terrain=terrain,
                random_seed=SEED,
                enable_forest=False,
                name=f"2d-{name}",
                rocks_start_params={
                    "nb_rocks": rocks,
                    "rocks_min_vol": 0.05,
                    "rocks_max_vol": 4.0,
                    "rocks_min_x": 2.0,
                    "rocks_max_x": 20.0,
                    "rocks_min_z": 1.0,
                    "rocks_max_z": 5.0,
                    "rocks_vx": 1.0,
                    "rocks_vz": 0.0,
                    "rocks_angVel": 0.0,
                    "rocks_density": 2650.0,
                },
            )
        else:
            import platrock.ThreeD.Objects as objects
            import platrock.ThreeD.Simulations as simulations

            paths = write_terrain_3d(
                directory / f"3d-{name}",
                EMBANKMENT,
                bounce_model_number=number,
                face_soil=face_soil,
                facing=facing,
                rocks=rocks,
            )
            terrain = objects.Terrain(DEM_asc=paths["dem"], soil_params_geojson=paths["soil"])
            simulation = simulations.Simulation(
                terrain=terrain,
                random_seed=SEED,
                enable_forest=False,
                rocks_start_params_geojson=paths["rocks"],
                name=f"3d-{name}",
            )
        report = simulation.get_parameters_verification_report()
        errors = [text for kind, text in report.messages if kind == "E"]
        if errors:
            raise RuntimeError(f"PlatRock refused the {dimension}-D {name} scenario: {errors}")
        start = time.perf_counter()
        simulation.run()
        wall = time.perf_counter() - start
        if simulation.status != "finished":
            raise RuntimeError(f"PlatRock's {dimension}-D {name} run ended with status {simulation.status!r}")
    finally:
        BounceModels.number_to_model_correspondance[number] = original
    output = simulation.output
    final_x = np.array([output.get_contacts_pos(i)[-1][0] for i in range(len(output.volumes))])
    costs = np.array([cost for cost, _ in probed.records])
    vertical = np.array([vel[-1] for _, vel in probed.records])
    heights = np.maximum(vertical, 0.0) ** 2 / (2.0 * GRAVITY)
    result = {
        "rocks": int(len(final_x)),
        "wall_time_s": wall,
        "face_impacts": int(len(costs)),
        "face_impact_cost_us_median": float(np.median(costs) * 1e6) if len(costs) else None,
        "passed_crest_fraction": float(np.mean(final_x > EMBANKMENT.crest_end)),
        "rebound_height_m": {q: float(np.quantile(heights, float(q))) for q in ("0.5", "0.9", "0.99")}
        if len(heights)
        else None,
        "rebound_heights_m": heights.tolist(),
    }
    if name in SURROGATES:
        result["rockbounce"] = simulation.number_to_bounce_model_instance[number].summary()
        result["facing"] = facing
    return result


def chart(payload: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {
        "rockbounce": "tab:blue",
        "rockbounce-embankment": "tab:green",
        "rockbounce-embankment-soft": "tab:olive",
        "classical": "tab:orange",
        "bourrier": "tab:red",
    }
    dimensions = [key for key in ("2d", "3d") if key in payload["scenarios"]]
    figure, axes = plt.subplots(2, len(dimensions), figsize=(6 * len(dimensions), 8), squeeze=False)
    for column, key in enumerate(dimensions):
        scenario = payload["scenarios"][key]
        top = max((max(r["rebound_heights_m"]) for r in scenario.values() if r["rebound_heights_m"]), default=1.0)
        bins = np.linspace(0.0, top, 30)
        for name in MODELS:
            r = scenario[name]
            axes[0, column].hist(
                r["rebound_heights_m"],
                bins=bins,
                histtype="step",
                color=colours[name],
                lw=1.8,
                label=f"{name}: {r['face_impacts']} face impacts",
            )
        axes[0, column].set_xlabel("rebound apex above the impact point [m]")
        axes[0, column].set_ylabel("face impacts")
        axes[0, column].set_title(f"PlatRock {key.upper()}: rebound heights off the uphill face")
        axes[0, column].legend()
        fractions = [scenario[name]["passed_crest_fraction"] for name in MODELS]
        bars = axes[1, column].bar(MODELS, fractions, color=[colours[name] for name in MODELS])
        for bar, name in zip(bars, MODELS):
            cost = scenario[name]["face_impact_cost_us_median"]
            axes[1, column].annotate(
                f"{cost:.0f} µs\n/ impact" if cost else "no impact",
                (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                ha="center",
                va="bottom",
                fontsize=8,
            )
        axes[1, column].tick_params(axis="x", labelrotation=20)
        axes[1, column].set_ylim(0.0, 1.0)
        axes[1, column].set_ylabel("fraction of blocks beyond the crest")
        axes[1, column].set_title(f"{scenario['rockbounce']['rocks']} blocks, random_seed {SEED}")
    figure.tight_layout()
    figure.savefig(path, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rocks-2d", type=int, default=400)
    parser.add_argument("--rocks-3d", type=int, default=60)
    args = parser.parse_args()
    parameters = fitted_parameters()
    payload = {
        "machine": machine(),
        "seed": SEED,
        "embankment": EMBANKMENT.__dict__,
        "fitted_to_training_runs": parameters,
        "scenarios": {},
    }
    with tempfile.TemporaryDirectory() as folder:
        directory = Path(folder)
        adapter.offline_forest_table(directory / "platrock_data")
        import os

        os.chdir(directory)  # PlatRock writes a log beside each simulation
        for key, dimension, rocks in (("2d", 2, args.rocks_2d), ("3d", 3, args.rocks_3d)):
            payload["scenarios"][key] = {
                name: run_scenario(dimension, name, parameters, rocks, directory) for name in MODELS
            }
    for key, scenario in payload["scenarios"].items():
        for name, r in scenario.items():
            extra = f", out of domain {r['rockbounce']['out_of_domain_impacts']}" if "rockbounce" in r else ""
            print(
                f"{key} {name:>10}: {r['face_impacts']} face impacts, "
                f"{r['face_impact_cost_us_median'] or float('nan'):.0f} us each, "
                f"beyond the crest {r['passed_crest_fraction']:.3f}, rebound apex median "
                f"{(r['rebound_height_m'] or {}).get('0.5', float('nan')):.2f} m{extra}"
            )
    path = write_json("platrock_embankment.json", payload)
    chart(payload, path.with_suffix(".png"))
    print(f"wrote {path.with_suffix('.png')}")


if __name__ == "__main__":
    main()
