"""The paper's simulation from Python, and a 1,000-run Monte Carlo on a local Dask cluster.

Ren, Sun & Ma, "Passivity-based control of an omnidirectional mobile robot", Figs. 3 to 7:
the circle of 0.8 m in 30 s with the heading ramp from t = 10 s, eq. (11) with K_p = 20 I
sampled every 10 ms, on the per-wheel plant whose contact radius switches (Remark 2).
Then the robot's mass is uncertain (30..36 kg, the controller's model keeps 33 kg) and the
heading gain is spread over 10..30 V/rad: 1,000 Latin-hypercube runs as Dask tasks.

    pip install ./crates/omnipbc-py matplotlib "dask[distributed]"
    python examples/python/paper.py [--out DIR] [--runs 1000] [--workers 2]

Writes DIR/paper-circle.png (the run), DIR/monte-carlo.png (the sweep), DIR/paper-circle/
(the CLI's timeseries.csv and metrics.json) and DIR/monte-carlo.csv (the sweep's rows).
"""

from __future__ import annotations

import argparse
import pathlib
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from distributed import Client, LocalCluster  # noqa: E402

import omnipbc  # noqa: E402
import omnipbc.dask  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parents[2]


def main() -> None:
    ap = argparse.ArgumentParser(description="The paper's run and a Monte Carlo on Dask")
    ap.add_argument("--out", type=pathlib.Path, default=pathlib.Path("out/python-paper"))
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    # 1. The paper's run.
    scenario = omnipbc.Scenario.load(REPO / "scenarios" / "paper-circle.toml")
    t0 = time.perf_counter()
    r = omnipbc.run(scenario)
    print(f"paper-circle: {len(r.t)} rows in {time.perf_counter() - t0:.3f} s")
    for w in r.metrics["windows"]:
        print(
            f"  window {w['start']:>4}-{w['end']:<4} s: max translation error "
            f"{1e3 * w['max_translation_error_m']:.2f} mm, max heading error "
            f"{1e3 * w['max_heading_error_rad']:.2f} mrad"
        )
    r.plot(args.out / "paper-circle.png")
    r.save(args.out / "paper-circle", overwrite=True)

    # 2. The Monte Carlo on a local Dask cluster (any distributed.Client works the same).
    axes = {"plant.true.mass": (30.0, 36.0), "controller.kp[2]": (10.0, 30.0)}
    with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                      host="127.0.0.1", dashboard_address=None) as cluster, Client(cluster) as client:
        t0 = time.perf_counter()
        mc = omnipbc.dask.sweep(scenario, sample=axes, runs=args.runs, seed=1, client=client)
        took = time.perf_counter() - t0
    print(f"monte carlo: {mc.runs} runs on {args.workers} Dask workers in {took:.1f} s")
    (args.out / "monte-carlo.csv").write_text(mc.to_csv())
    late = mc["w1_max_translation_error_m"]
    print(f"  max translation error after t = 10 s: median {1e3 * float(sorted(late)[len(late) // 2]):.2f} mm, "
          f"worst {1e3 * float(late.max()):.2f} mm; all complete: {bool(mc['complete'].all())}")

    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    sc = ax[0].scatter(mc["plant.true.mass"], 1e3 * late, c=mc["controller.kp[2]"], s=6)
    ax[0].set(xlabel="true mass [kg] (model: 33 kg)", ylabel="max e_xy after 10 s [mm]")
    fig.colorbar(sc, ax=ax[0], label="K_p,theta [V/rad]")
    ax[1].hist(1e3 * mc["w1_max_heading_error_rad"], bins=40)
    ax[1].set(xlabel="max heading error after 10 s [mrad]", ylabel="runs")
    fig.suptitle(f"{mc.runs} runs of paper-circle, Latin hypercube")
    fig.savefig(args.out / "monte-carlo.png", dpi=120)
    print(f"wrote {args.out}/")


if __name__ == "__main__":
    main()
