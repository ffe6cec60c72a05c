"""The demo team on the development cities (the figures in docs/city.md, "Measured").

Run from the repository root after ``python benchmarks/measure_real_cities.py --seeds 10``
(and ``--visibility both`` for the paper's road rule):

* ``python docs/figures/plot_real_cities.py`` draws docs/figures/real_cities_identified.png
  from out/bench/real_cities.json: the fraction of the 8 targets identified in 600 s per city,
  the mean over the seeds (bars) and each seed (dots), for each visibility rule measured, with
  issue #19's 60 % line;
* ``--missions`` also runs pipelines/real_city.toml on each city (targets seed 1, mission seed
  1) through the render stage and copies its plan view to docs/figures/mission_<name>.png.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))
from measure_real_cities import CITIES  # noqa: E402

OUT = Path(__file__).resolve().parent
RESULTS = ROOT / "out" / "bench" / "real_cities.json"
LABELS = {
    "moscow_ostankino": "Moscow\nOstankino",
    "san_francisco_downtown": "San Francisco\nFiDi",
    "manhattan_west_village": "Manhattan\nWest Village",
    "zug": "Zug",
    "salt_lake_city": "Salt Lake City\n(open ground)",
}
RULES = {"": ("line of sight (pipelines/real_city.toml)", "tab:blue"),
         "@both": ("same-road rule and line of sight (the paper's rule)", "tab:grey")}


def plot_results(results: dict, out: Path) -> Path:
    names = [n for n in CITIES if n in results and results[n].get("runs")]
    fig, ax = plt.subplots(figsize=(8.0, 4.2))
    width = 0.38
    for k, (tag, (label, colour)) in enumerate(RULES.items()):
        x = np.arange(len(names)) + (k - 0.5) * width
        means, dots = [], []
        for n in names:
            runs = results.get(n + tag, {}).get("runs", [])
            fr = [r["fraction"] for r in runs]
            means.append(np.mean(fr) if fr else np.nan)
            dots.append(fr)
        ax.bar(x, means, width * 0.92, color=colour, alpha=0.75, label=label)
        for xi, fr in zip(x, dots, strict=True):
            jitter = np.linspace(-0.12, 0.12, len(fr)) * width if fr else []
            ax.plot(xi + np.asarray(jitter), fr, "k.", ms=3)
    ax.axhline(0.6, color="tab:red", lw=1, ls="--", label="issue #19: 60 %")
    ax.set_xticks(np.arange(len(names)), [LABELS.get(n, n) for n in names], fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("fraction of 8 targets identified in 600 s")
    seeds = max(len(results[n]["runs"]) for n in names)
    ax.set_title(f"The demo team (1 SUAV, 4 MAVs) on real cities, seeds 1..{seeds}",
                 fontsize=10)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.2), ncol=2)
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)
    return out


def pipeline_sets(name: str) -> list[str]:
    """``counter run --set`` items that point pipelines/real_city.toml at city ``name``."""
    source, opts = CITIES[name]
    sets = [f"source={source}", f"bbox={opts.get('bbox', '')}",
            f"crs={opts.get('crs', '')}", f"height_attr={opts.get('height_attr', '')}",
            f"roads={opts.get('roads', '')}", "targets_seed=1", "seed=1"]
    if opts.get("layers"):
        sets.append("layers=[" + ", ".join(f'"{p}"' for p in opts["layers"]) + "]")
    if name == "salt_lake_city":  # (no streets in its layer: targets on open ground)
        sets.append("placement=area")
    return sets


def render_missions() -> list[Path]:
    from counter_cli.pipeline import parse_set, run_pipeline

    written = []
    for name, (source, _opts) in CITIES.items():
        if not source.exists():
            print(f"{name}: skipped ({source} not found)")
            continue
        with tempfile.TemporaryDirectory() as tmp:
            run_pipeline(ROOT / "pipelines" / "real_city.toml", Path(tmp),
                         variables=parse_set(pipeline_sets(name)))
            dst = OUT / f"mission_{name}.png"
            shutil.copyfile(Path(tmp) / "figures" / "plan.png", dst)
            written.append(dst)
            print(f"{name}: {dst}")
    return written


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--missions", action="store_true",
                    help="also run pipelines/real_city.toml on each city and copy its plan")
    args = ap.parse_args()
    print(plot_results(json.loads(RESULTS.read_text()), OUT / "real_cities_identified.png"))
    if args.missions:
        render_missions()


if __name__ == "__main__":
    main()
