"""Make the figures of the README and the docs site (a developer tool; not part of the package).

    python scripts/docs_figures.py                                   # picture + charts into docs/figures
    python scripts/docs_figures.py --paper results                   # also copy the paper's figures
    python scripts/docs_figures.py --leaderboard docs/data/leaderboard.json --only charts

Writes into ``--out`` (default ``docs/figures``):

* ``descents.png``: the picture of the README and the docs' home page. Left, a few descents of
  ``ParachuteGlide-v0`` from the same seeded starts, flown uncontrolled (zero action: the paper's
  parachute) and steered by the guidance baseline (``parachute_env.guidance.GuidanceController``)
  onto the episode's target. Right, the landing footprint of ``--n-samples`` random drops
  (``stochastic.landing_footprint``) in the random winds of the Gusty preset, uncontrolled and
  steered by the guidance baseline, about the nominal drift point, with the steered CEP circles.
* ``footprint_compare.png``: the same two footprints as ``parachute-glide footprint --compare``
  draws them (``stochastic.footprint.figures.plot_steered``), with the steered CEP90's interval
  against the number of drops.
* ``headline.png``: median miss and CEP90 per task of the deployable controllers that read only the
  observation (the guidance baseline, calibrated, with the identified wind, and the shipped policy
  where it reads only the observation), from the leaderboard JSON.
* ``leaderboard.png``: every controller of the leaderboard JSON per task, the oracles (they read the
  simulator's state) hatched.
* on stdout, with the charts, the README's results table from the same JSON.
* ``paper/fig*.png``: with ``--paper DIR``, the figures that ``parachute-glide reproduce --out DIR``
  wrote, copied as they are.

The leaderboard JSON is what ``parachute-glide leaderboard --n-episodes 200 --seed 50000 --json F``
writes: ``{env_id: {"controllers": {key: {"median_miss", "cep90", ...}}, "seeds": {...}}}``. The
docs build (``docs/hooks.py``) renders its tables from the same file.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import shutil
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

#: The evaluator's keys before the renaming of the guidance baseline, read as the new ones.
OLD_KEYS = {"heuristic": "guidance", "heuristic_calibrated": "guidance_calibrated",
            "heuristic_wind_id": "guidance_identified", "heuristic_turn_around": "guidance_turn_around",
            "planner_identified": "planner_wind_id"}
#: (key, label, reads the simulator's state)
CONTROLLERS = [("guidance", "guidance", False), ("guidance_turn_around", "guidance, turn-around gains", False),
               ("guidance_calibrated", "guidance, calibrated", False),
               ("guidance_identified", "guidance, identified wind", False),
               ("policy", "shipped policy", None), ("predictor_corrector", "predictor-corrector", False),
               ("predictor_estimating", "predictor-corrector on estimates", False),
               ("predictor_ekf", "predictor-corrector on one joint filter", False),
               ("oracle_predictor", "predictor-corrector, oracle", True),
               ("planner_wind_id", "planner, identified wind", True), ("oracle_informed", "planner, forecast wind", True),
               ("planner", "planner, clairvoyant", True)]
DEPLOYABLE = ("guidance", "guidance_calibrated", "guidance_identified", "predictor_estimating", "predictor_ekf",
              "policy")
#: Tasks whose shipped policy carries the predictor-corrector (it reads the simulator's state).
STATE_POLICIES = {"ParachuteGlideGusty-v0"}
SHORT = {"ParachuteGlide-v0": "paper's wind", "ParachuteGlideCalm-v0": "calm air",
         "ParachuteGlideGusty-v0": "random winds", "ParachuteGlideLargeTilt-v0": "large tilt",
         "ParachuteGlideUnstable-v0": "unstable", "ParachuteGlideTurbulent-v0": "turbulence",
         "ParachuteGlideField-v0": "field"}
FLOOR = 1e-3  # misses are drawn on a log axis; a 0.000 L miss sits on this floor


def load_board(path: pathlib.Path) -> dict:
    board = json.loads(path.read_text())
    board = {k: v for k, v in board.items() if isinstance(v, dict) and "controllers" in v}  # tasks only
    for entry in board.values():
        entry["controllers"] = {OLD_KEYS.get(k, k): s for k, s in entry.get("controllers", {}).items()}
    return board


def _bars(ax, board, keys, stat, title, floor=FLOOR):
    tasks = list(board)
    width = 0.8 / len(keys)
    for j, (key, label, state) in enumerate(keys):
        vals, hatch = [], []
        for env_id in tasks:
            s = board[env_id]["controllers"].get(key)
            oracle = state if state is not None else env_id in STATE_POLICIES
            vals.append(np.nan if s is None else max(s[stat], floor))
            hatch.append(oracle)
        x = np.arange(len(tasks)) + (j - (len(keys) - 1) / 2) * width
        bars = ax.bar(x, vals, width, label=label, color=f"C{j}")
        for b, h in zip(bars, hatch):
            if h:
                b.set_hatch("///")
                b.set_edgecolor("white")
    ax.set_yscale("log")
    ax.set_ylim(floor * 0.8, None)
    ax.set_xticks(np.arange(len(tasks)), [SHORT.get(t, t) for t in tasks], rotation=20, ha="right", fontsize=8)
    ax.set_ylabel(f"{'median miss' if stat == 'median_miss' else 'CEP90'} [L]")
    ax.axhline(0.5, color="k", lw=0.6, ls=":")
    ax.set_title(title, fontsize=10)
    ax.grid(axis="y", which="both", alpha=0.2)


def headline_markdown(board: dict) -> str:
    """The README's results table (median / CEP90 in L of the deployable controllers)."""
    lines = ["| task | guidance | guidance, calibrated | guidance, identified wind | predictor-corrector on estimates "
             "| predictor-corrector on one joint filter | shipped policy |",
             "|---|---|---|---|---|---|---|"]
    for env_id, entry in board.items():
        cells = []
        for key in DEPLOYABLE:
            s = entry["controllers"].get(key)
            if s is None:
                cells.append("(none shipped)" if key == "policy" else "")
            elif key == "policy" and (env_id in STATE_POLICIES or s.get("privileged")):
                cells.append("(reads the simulator's state)")
            else:
                cells.append(f"{s['median_miss']:.3f} / {s['cep90']:.3f}")
        lines.append(f"| `{env_id}` | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def headline_chart(board: dict, out: pathlib.Path) -> pathlib.Path:
    import matplotlib.figure

    keys = [c for c in CONTROLLERS if c[0] in DEPLOYABLE]
    shown = {env_id: {**e, "controllers": {k: s for k, s in e["controllers"].items()
                                           if not (k == "policy" and env_id in STATE_POLICIES)}}
             for env_id, e in board.items()}
    fig = matplotlib.figure.Figure(figsize=(11, 3.8), layout="constrained")
    axes = fig.subplots(1, 2)
    for ax, stat in zip(axes, ("median_miss", "cep90")):
        _bars(ax, shown, keys, stat, f"{'Median miss' if stat == 'median_miss' else 'CEP90'}, held-out episodes "
                                     "50000-50199", floor=0.01)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize=8)
    fig.suptitle("Deployable controllers (they read the observation and a nominal model); dotted line: 0.5 L.\n"
                 "The random-wind policy carries the simulator and is left out; the turbulence task ships none.", fontsize=9)
    path = out / "headline.png"
    fig.savefig(path, dpi=110)
    return path


def leaderboard_chart(board: dict, out: pathlib.Path) -> pathlib.Path:
    import matplotlib.figure

    fig = matplotlib.figure.Figure(figsize=(12, 7.2), layout="constrained")
    axes = fig.subplots(2, 1)
    for ax, stat in zip(axes, ("median_miss", "cep90")):
        _bars(ax, board, CONTROLLERS, stat, f"{'Median miss' if stat == 'median_miss' else 'CEP90'} "
                                            "(hatched: reads the simulator's state; 0.000 L drawn at 0.001)")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize=8)
    path = out / "leaderboard.png"
    fig.savefig(path, dpi=100)
    return path


def descents_figure(out: pathlib.Path, n_descents: int, n_samples: int, seed: int) -> pathlib.Path:
    import gymnasium as gym
    import matplotlib.figure
    import matplotlib.patches as mpatches

    import parachute_env  # noqa: F401 - registers the ids
    from parachute_env.guidance import GuidanceController
    from stochastic import FootprintInputs, Uniform, landing_footprint
    from stochastic.footprint.figures import plot_steered

    fig = matplotlib.figure.Figure(figsize=(12, 5.0), layout="constrained")
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax = fig.add_subplot(1, 2, 2)

    env = gym.make("ParachuteGlide-v0")
    guidance = GuidanceController(env.unwrapped.config)
    for i in range(n_descents):
        for steer in (False, True):
            obs, _ = env.reset(seed=seed + i)
            track = [obs[9:12].copy()]
            done = False
            while not done:
                action = guidance(obs[None])[0] if steer else np.zeros(2, np.float32)
                obs, _, term, trunc, info = env.step(action)
                track.append(obs[9:12].copy())
                done = term or trunc
            t = np.array(track)
            kw = dict(color=f"C{i}", lw=1.6) if steer else dict(color=f"C{i}", lw=1.0, ls="--", alpha=0.6)
            ax3.plot(t[:, 0], t[:, 1], t[:, 2], **kw)
            ax3.scatter([t[-1, 0]], [t[-1, 1]], [0.0], color=f"C{i}", s=12 if steer else 8,
                        marker="o" if steer else "x")
    env.close()
    ax3.scatter([0], [0], [0], color="r", marker="+", s=120, lw=2)
    ax3.set_xlabel("x1 - target [L]")
    ax3.set_ylabel("y1 - target [L]")
    ax3.set_zlabel("height [L]")
    ax3.set_title(f"{n_descents} descents of ParachuteGlide-v0 (seeds {seed}-{seed + n_descents - 1}):\n"
                  "dashed uncontrolled, solid steered by the guidance baseline onto the target (+)", fontsize=9)
    ax3.view_init(elev=22, azim=-60)

    inputs = FootprintInputs(theta0=Uniform(0.0, 0.2), wind_amplitude=Uniform(0.0, 0.3),
                             wind_omega=Uniform(0.05, 0.6), wind_phase=Uniform(0.0, 2.0 * np.pi))
    free = landing_footprint(n_samples, seed=seed + 1, inputs=inputs)
    steered = landing_footprint(n_samples, seed=seed + 1, inputs=inputs, controller="guidance")
    tx, ty = steered.target
    for fp, label, colour in ((free, "uncontrolled", "0.55"), (steered, "steered by the guidance baseline", "C0")):
        ok = fp.ok
        ax.plot(fp.x[ok] - tx, fp.y[ok] - ty, ".", ms=2.5, alpha=0.5, color=colour, rasterized=True,
                label=f"{label}: CEP50 {fp.miss.cep50:.2f} L, CEP90 {fp.miss.cep90:.2f} L")
    for r, ls in ((steered.miss.cep50, "--"), (steered.miss.cep90, ":")):
        ax.add_patch(mpatches.Circle((0, 0), r, fill=False, ec="C0", ls=ls, lw=1.2))
    ax.plot(0, 0, "r+", ms=14, mew=2)
    ax.set_aspect("equal")
    ax.set_xlim(-10, 34)
    ax.set_ylim(-12, 12)
    ax.set_xlabel("x1f - drift point [L]  (the wind blows along +x1)")
    ax.set_ylabel("y1f - drift point [L]")
    ax.set_title(f"Landing footprint of {n_samples} drops in random winds 1 + A sin(omega z1 + phase),\n"
                 "theta0 ~ U[0, 0.2], aimed at the nominal drift point (+); circles: steered CEP50, CEP90",
                 fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    path = out / "descents.png"
    fig.savefig(path, dpi=100)
    compare = plot_steered(free, steered)
    compare.savefig(out / "footprint_compare.png", dpi=90)
    return path


def copy_paper(src: pathlib.Path, out: pathlib.Path) -> list[pathlib.Path]:
    figs = sorted(src.glob("fig*.png"))
    if not figs:
        raise SystemExit(f"no fig*.png in {src}: run `parachute-glide reproduce --out {src}` first")
    dest = out / "paper"
    dest.mkdir(parents=True, exist_ok=True)
    return [pathlib.Path(shutil.copy2(f, dest / f.name)) for f in figs]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=pathlib.Path, default=ROOT / "docs" / "figures")
    ap.add_argument("--leaderboard", type=pathlib.Path, default=ROOT / "docs" / "data" / "leaderboard.json",
                    help="the JSON of `parachute-glide leaderboard --n-episodes 200 --seed 50000 --json F`")
    ap.add_argument("--paper", type=pathlib.Path, help="a `parachute-glide reproduce` output folder to copy from")
    ap.add_argument("--only", choices=("picture", "charts", "paper"), action="append",
                    help="make only these (repeatable); default: the picture, the charts and, with --paper, the paper's")
    ap.add_argument("--n-descents", type=int, default=4)
    ap.add_argument("--n-samples", type=int, default=2000, help="drops of the footprint")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    only = set(args.only or ("picture", "charts", "paper"))
    args.out.mkdir(parents=True, exist_ok=True)
    written = []
    if "charts" in only:
        board = load_board(args.leaderboard)
        written += [headline_chart(board, args.out), leaderboard_chart(board, args.out)]
        print("The README's results table, from", args.leaderboard)
        print(headline_markdown(board))
    if "picture" in only:
        written.append(descents_figure(args.out, args.n_descents, args.n_samples, args.seed))
        written.append(args.out / "footprint_compare.png")
    if "paper" in only and args.paper is not None:
        written += copy_paper(args.paper, args.out)
    for path in written:
        print(f"wrote {path} ({path.stat().st_size // 1024} KiB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
