"""MkDocs hooks: the pages generated from the code and from the leaderboard JSON.

* one page per registered environment id (``docs/envs/<id>.md``), built from the presets of
  ``parachute_env.envs.presets`` (their table and configs) and the env's own docstring;
* one API page per public module of ``parachute_env``, ``stochastic`` and ``agents``, each a
  mkdocstrings directive (the modules are found by walking the packages, so a module added or
  removed needs no edit here);
* the leaderboard tables, rendered from ``docs/data/leaderboard.json``, the output of
  ``parachute-glide leaderboard --n-episodes 200 --seed 50000 --json docs/data/leaderboard.json``,
  wherever a page holds a ``<!-- leaderboard:... -->`` marker.

Nothing here is written into ``docs/``: the pages exist only in the built site.
"""

from __future__ import annotations

import inspect
import json
import pathlib
import re
import sys
import textwrap

from mkdocs.structure.files import File

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # document this checkout, not whatever copy is installed
    sys.path.insert(0, str(ROOT))

#: The packages the API reference covers, left to right in the layering.
PACKAGES = ("parachute_env", "stochastic", "agents")
#: Modules that are not part of the documented product: deprecated aliases and research devices that
#: live only in the history (commit 7ada5ea), in case a checkout still has them.
EXCLUDED = {"agents.heuristic", "agents.distill", "agents.oracle", "agents.dispatch"}
LEADERBOARD = ROOT / "docs" / "data" / "leaderboard.json"

#: How the tables name the controllers (the evaluator's JSON keys; the older keys are read too).
CONTROLLERS = {
    "uncontrolled": ("uncontrolled (zero action)", None),
    "guidance": ("guidance baseline", "observation"),
    "guidance_calibrated": ("guidance, calibrated", "observation"),
    "guidance_identified": ("guidance, identified wind", "observation"),
    "guidance_turn_around": ("guidance, turn-around gains", "observation"),
    "predictor_corrector": ("predictor-corrector (`PredictorCorrector`)", "observation"),
    "predictor_estimating": ("predictor-corrector on estimates, delay-compensated (`EstimatingPredictorCorrector`)",
                             "observation"),
    "predictor_ekf": ("predictor-corrector on one joint filter of state, wind and parameters (`EKFPredictorCorrector`)",
                      "observation"),
    "oracle_predictor": ("predictor-corrector, oracle (`OraclePredictorCorrector`)", "state"),
    "planner": ("clairvoyant planner: true state, model, wind and gusts (`OraclePlanner`)", "state"),
    "oracle_informed": ("informed planner: true state and model, the forecast wind (`OraclePlanner(wind=\"forecast\")`)",
                        "state"),
    "planner_wind_id": ("planner, identified wind (`OraclePlanner(wind=\"identified\")`)", "state"),
    "policy": ("shipped policy", None),
}
OLD_KEYS = {"heuristic": "guidance", "heuristic_calibrated": "guidance_calibrated",
            "heuristic_wind_id": "guidance_identified", "heuristic_turn_around": "guidance_turn_around",
            "planner_identified": "planner_wind_id"}
#: Shipped policies that carry a model of the simulator (they read its state, as the oracles do).
STATE_POLICIES = {"ParachuteGlideGusty-v0"}
#: The seed groups of the shipped recipes, as the leaderboard names them.
GROUPS = {"ppo": "PPO", "ppo+targets": "PPO fine-tuned on wide targets", "ppo+gains": "PPO on the turn-around guidance",
          "ppo+wind+predictor0.5x1+fade40": "PPO on the predictor-corrector",
          "v0": "recipe `v0`", "v0-wide": "recipe `v0-wide`", "calm-turn": "recipe `calm-turn`",
          "gusty-pred": "recipe `gusty-pred`", "largetilt": "recipe `largetilt`", "unstable": "recipe `unstable`",
          "unstable-wide": "recipe `unstable-wide`", "field": "recipe `field` (PPO)", "field-sac": "recipe `field-sac` (SAC)",
          "field-residual": "recipe `field-residual` (PPO on the field controller)",
          "field-ekf-residual": "recipe `field-ekf-residual` (PPO on the joint filter's predictor-corrector)"}

_nav_envs: list = []
_nav_api: list = []


# ---------------------------------------------------------------------------------------------
# what the pages are made of

def env_ids() -> list[str]:
    from parachute_env.envs.presets import PRESETS

    return list(PRESETS)


def preset_rows() -> dict[str, str]:
    """The presets module's table, id -> what differs (its docstring is the one source)."""
    from parachute_env.envs import presets

    rows: dict[str, str] = {}
    current = None
    for line in (presets.__doc__ or "").splitlines():
        m = re.match(r"``(ParachuteGlide\w*-v\d+)``\s+(.*)", line)
        if m:
            current = m.group(1)
            rows[current] = m.group(2).strip()
        elif current and line.startswith(" " * 8) and line.strip() and not line.strip().startswith("==="):
            rows[current] += " " + line.strip()
        elif line.strip().startswith("==="):
            current = None if current else current
    return {k: re.sub(r"``([^`]+)``", r"`\1`", v) for k, v in rows.items()}


def env_docstring() -> str:
    from parachute_env.envs.glide import ParachuteGlideEnv

    doc = inspect.getdoc(ParachuteGlideEnv) or ""
    doc = re.sub(r":(?:class|func|data|mod|meth|attr):`~?([^`]+)`", r"`\1`", doc)
    doc = re.sub(r"``([^`]+)``", r"`\1`", doc)
    return re.sub(r"^## ", "### ", doc, flags=re.M)


def _fmt_value(v) -> str:
    if hasattr(v, "__dataclass_fields__"):
        fields = {k: getattr(v, k) for k in v.__dataclass_fields__}
        return f"{type(v).__name__}({', '.join(f'{k}={x!r}' for k, x in fields.items())})"
    if isinstance(v, tuple):
        return "(" + ", ".join(f"{x:.6g}" if isinstance(x, float) else repr(x) for x in v) + ")"
    return repr(v)


def load_board() -> dict:
    board = json.loads(LEADERBOARD.read_text())
    board = {k: v for k, v in board.items() if isinstance(v, dict) and "controllers" in v}  # tasks only
    for entry in board.values():
        entry["controllers"] = {OLD_KEYS.get(k, k): s for k, s in entry.get("controllers", {}).items()}
    return board


def _miss(s) -> str:
    return f"{s['median_miss']:.3f} / {s['cep90']:.3f}"


def table_task(board: dict, env_id: str) -> str:
    entry = board.get(env_id)
    if not entry:
        return f"*(no row for {env_id} in `docs/data/leaderboard.json`)*"
    head = ["| controller | reads | median miss / CEP90 (L) | within 0.5 L | failures | control effort | ms per decision |",
            "|---|---|---|---|---|---|---|"]
    deployable, oracles = [], []
    for key, s in entry["controllers"].items():
        name, reads = CONTROLLERS.get(key, (key, None))
        if key == "policy":
            reads = "state" if env_id in STATE_POLICIES else "observation"
        if "privileged" in s:  # what the evaluator recorded
            reads = "state" if s["privileged"] else "observation"
        lines = oracles if reads == "state" else deployable
        reads = {"observation": "observation", "state": "**simulator state** (oracle)"}.get(reads, "")
        lines.append(f"| {name} | {reads} | {_miss(s)} | {100 * s['success_rate']:.1f} % | "
                     f"{100 * s['failure_rate']:.1f} % | {s['control_effort']:.1f} | "
                     f"{s.get('compute_per_decision_ms', float('nan')):.3f} |")
    for algo, agg in entry.get("seeds", {}).items():
        m, c = agg["median_miss_iqm_ci"], agg["cep90_iqm_ci"]
        runs = agg.get("runs", [])
        label = GROUPS.get(algo, algo)
        rates = [r["success_rate"] for r in runs if "success_rate" in r]
        succ = f"{100 * sum(rates) / len(rates):.1f} %" if rates else ""
        oracle = agg["privileged"] if "privileged" in agg else ("predictor" in algo or "pred" in algo)
        lines = oracles if oracle else deployable
        reads = "**simulator state** (oracle)" if oracle else "observation"
        lines.append(f"| {label}, IQM of {len(runs) or 5} training seeds [95 % CI] | {reads} | "
                     f"{m[0]:.3f} [{m[1]:.3f}, {m[2]:.3f}] / {c[0]:.3f} [{c[1]:.3f}, {c[2]:.3f}] | "
                     f"{succ} | | | |")
    out = ["Deployable controllers:", "", *head, *deployable]
    if oracles:
        out += ["", "Oracles (yardsticks that read the simulator's truth):", "", *head, *oracles]
    return "\n".join(out)


def table_headline(board: dict) -> str:
    """The README's results table, as scripts/docs_figures.py prints it (one source for both)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("docs_figures", ROOT / "scripts" / "docs_figures.py")
    figures = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(figures)
    return figures.headline_markdown(board)


def env_page(env_id: str, rows: dict[str, str], board: dict | None) -> str:
    from parachute_env.envs.presets import PRESETS

    cfg = PRESETS[env_id]
    overrides = "\n".join(f"| `{k}` | `{_fmt_value(v)}` |" for k, v in cfg.items()) or "| (none) | |"
    try:
        try:
            from agents.policy_folder import SHIPPED_POLICIES  # reads no model: no torch needed
        except ImportError:
            from agents.training import SHIPPED_POLICIES

        folder = SHIPPED_POLICIES.get(env_id)
        shipped = f"`{pathlib.Path(folder).relative_to(ROOT)}`" if folder is not None else "none"
    except Exception:  # noqa: BLE001 - the page still builds without the agents package
        shipped = "see [Steering](../steering.md)"
    board_md = table_task(board, env_id) if board else "*(no leaderboard JSON)*"
    return f"""# {env_id}

<!-- generated by docs/hooks.py from parachute_env.envs.presets and the env's docstring -->

**What differs from `ParachuteGlide-v0`:** {rows.get(env_id, '')}

```python
import gymnasium as gym
import parachute_env  # registers the ids

env = gym.make("{env_id}")
envs = gym.make_vec("{env_id}", num_envs=4096, vectorization_mode="vector_entry_point")
```

## Preset config

The preset updates the default config (`parachute_env.envs.DEFAULT_CONFIG`) with:

| key | value |
|---|---|
{overrides}

`gym.make("{env_id}", config={{...}})` updates it further.

## Shipped policy

{shipped} (`agents.training.SHIPPED_POLICIES["{env_id}"]`; `parachute-glide evaluate --env-id {env_id}` flies it).

## Leaderboard

Held-out episodes 50000-50199 (`parachute-glide leaderboard --n-episodes 200 --seed 50000 --json docs/data/leaderboard.json`);
"reads" says whether a controller acts on the observation alone or reads the simulator's true state.

{board_md}

## The environment

The env's docstring (`help(env.unwrapped)`), common to every id:

{env_docstring()}
"""


def public_modules() -> list[str]:
    names = []
    for pkg in PACKAGES:
        base = ROOT / pkg
        for path in sorted(base.rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            if any(p.startswith("_") for p in parts) or "tests" in parts:
                continue
            name = ".".join(parts)
            if name in EXCLUDED or any(name.startswith(e + ".") for e in EXCLUDED):
                continue
            names.append(name)
    return names


#: Modules whose docstrings the numpy parser cannot read whole (text after a section's last item at
#: the items' indent); they render as plain Markdown instead.
PLAIN_DOCSTRINGS: set[str] = set()


def api_page(module: str) -> str:
    style = "\n      docstring_style: sphinx\n      docstring_options: {}" if module in PLAIN_DOCSTRINGS else ""
    return (f"# `{module}`\n\n::: {module}\n    options:\n      show_root_heading: false\n"
            f"      heading_level: 2{style}\n")


def api_index(modules: list[str]) -> str:
    lines = ["# API reference", "",
             "Generated from the docstrings by mkdocstrings. The packages are layered left to right: "
             "`parachute_env` (the model and the environments) <- `stochastic` (the paper's analysis and the "
             "footprints) <- `agents` (controllers, training, evaluation); no package imports one to its right.", ""]
    for pkg in PACKAGES:
        lines += [f"## `{pkg}`", ""]
        lines += [f"* [`{m}`]({m}.md)" for m in modules if m == pkg or m.startswith(pkg + ".")]
        lines.append("")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# mkdocs events

def on_config(config, **kwargs):
    global _nav_envs, _nav_api
    ids = env_ids()
    modules = public_modules()
    _nav_envs = [{"Overview": "envs/index.md"}] + [{i: f"envs/{i}.md"} for i in ids]
    _nav_api = [{"Overview": "api/index.md"}] + [{m: f"api/{m}.md"} for m in modules]
    nav = []
    for item in config["nav"]:
        (title, target), = item.items()
        if target == "envs/index.md":
            item = {title: _nav_envs}
        elif target == "api/index.md":
            item = {title: _nav_api}
        nav.append(item)
    config["nav"] = nav
    return config


def on_files(files, config, **kwargs):
    board = load_board() if LEADERBOARD.is_file() else None
    rows = preset_rows()
    for env_id in env_ids():
        files.append(File.generated(config, f"envs/{env_id}.md", content=env_page(env_id, rows, board)))
    modules = public_modules()
    files.append(File.generated(config, "api/index.md", content=api_index(modules)))
    for m in modules:
        files.append(File.generated(config, f"api/{m}.md", content=api_page(m)))
    return files


_MARKER = re.compile(r"<!-- leaderboard:(\S+) -->")


def on_page_markdown(markdown, page, config, files, **kwargs):
    if page.file.src_uri == "changelog.md":  # CHANGELOG.md, its links made relative to docs/
        text = (ROOT / "CHANGELOG.md").read_text().replace("](docs/", "](")
        markdown = re.sub(r"<!-- include: CHANGELOG.md[^>]*-->", lambda _: text, markdown)
    if "<!-- leaderboard:" not in markdown:
        return markdown
    board = load_board() if LEADERBOARD.is_file() else {}

    def render(m):
        what = m.group(1)
        if what == "presets":
            rows = preset_rows()
            return "\n".join(["| id | what differs from `ParachuteGlide-v0` |", "|---|---|"]
                             + [f"| [`{i}`]({i}.md) | {rows.get(i, '')} |" for i in env_ids()])
        if what == "headline":
            return table_headline(board)
        if what == "all":
            return "\n\n".join(f"### {env_id}\n\n{table_task(board, env_id)}" for env_id in board)
        return table_task(board, what)

    return _MARKER.sub(render, markdown)


def dedent(text: str) -> str:  # kept for pages that embed docstrings
    return textwrap.dedent(text)
