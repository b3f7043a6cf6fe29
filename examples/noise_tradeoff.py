"""Observer bandwidth against measurement noise: the trade-off table of docs/guide/effects.md.

Run: python examples/noise_tradeoff.py
One batched simulation of the paper scenario (EESO) over a grid of observer bandwidths
and pose-noise levels; prints, as a Markdown table, the steady RMS heading-point error
in millimetres (the best bandwidth of each noise level in bold).
"""

from __future__ import annotations

import itertools

import eeso

BANDWIDTHS = [10.0, 20.0, 40.0, 80.0, 160.0, 320.0]
NOISE = [0.0, 0.005, 0.02]


def main() -> None:
    sc = eeso.load_scenario(overrides={"simulation.duration": 10.0})
    grid = list(itertools.product(NOISE, BANDWIDTHS))
    df = eeso.simulate_batch(
        sc,
        vary={
            "sensor.noise_std": [[s, s, s] for s, _ in grid],
            "observer.bandwidth": [bw for _, bw in grid],
        },
        controller="eeso",
    )
    df["noise"] = [s for s, _ in grid]
    table = df.pivot(index="noise", columns="observer.bandwidth", values="rms_error") * 1e3
    print(
        "steady RMS heading-point error [mm], EESO, 10 s runs; columns: observer.bandwidth [rad/s]"
    )
    header = "| noise std [m, m, rad] | " + " | ".join(f"{bw:g} rad/s" for bw in BANDWIDTHS) + " |"
    print(header)
    print("|" + "---|" * (len(BANDWIDTHS) + 1))
    for noise, row in table.iterrows():
        best = row.idxmin()
        cells = [f"**{v:.2f}**" if bw == best else f"{v:.2f}" for bw, v in row.items()]
        print(f"| {noise:g} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
