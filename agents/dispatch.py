"""One policy made of specialists: each step of each parachute is flown by the member policy trained
on the slice of the task's wind that the parachute has identified.

A generalist trained over the whole range of a randomised wind (``ParachuteGlideGusty-v0``: an
amplitude A in [0, 0.3] and omega in [0.05, 0.6] per episode) is less precise in every part of it
than a policy trained on that part alone. The wind's parameters are not hidden for long:
:class:`agents.wind_id.WindIdentifier` knows A and omega after two observations. A *dispatch*
folder holds K member policies, member k trained on the task with ``wind_<field>_range`` narrowed
to ``[edges[k], edges[k + 1]]`` (or to any range that holds it: a generalist may fly a slice), and :func:`load_dispatch` flies, at every step, each parachute's
action from the member whose slice holds its identified ``field`` (before the law is identified,
on an episode's first observation, the amplitude read is the wind's deviation felt then and omega
reads 0, so a split on omega flies every first step with member 0; a value outside the edges goes
to the nearest end member).

The folder is a policy folder to :func:`agents.training.load_policy` (so ``scripts/evaluate_agent.py
--policy DIR`` and :data:`agents.training.SHIPPED_POLICIES` take it as they take any policy; the
leaderboard's seed groups are training runs, which it is not): ``dispatch.json`` (field, edges, member folder names), ``train_args.json`` (the task,
for :func:`agents.training.config_mismatch`, and each member's own record) and the members, copied
in whole (``member0``, ``member1``, ...), so the folder stands alone. It is flown, not trained:
``--init-policy`` and ``--base-policy`` refuse it (name one of its members).

>>> from agents.dispatch import DISPATCH_FIELDS
>>> DISPATCH_FIELDS
('amplitude', 'omega')
"""

from __future__ import annotations

import json
import pathlib
import re
import shutil
from typing import Callable

import numpy as np

from parachute_env.validate import finite_real

__all__ = ["DISPATCH_FILE", "DISPATCH_FIELDS", "is_dispatch", "load_dispatch", "save_dispatch"]

DISPATCH_FILE = "dispatch.json"
#: The identified quantities a dispatch may split on (columns of agents.wind_id.FEATURE_NAMES) and
#: the config key of each one's range.
DISPATCH_FIELDS = ("amplitude", "omega")
_RANGE_KEY = {"amplitude": "wind_amplitude_range", "omega": "wind_omega_range"}


def is_dispatch(path) -> bool:
    """Whether ``path`` is a dispatch folder (holds :data:`DISPATCH_FILE`)."""
    return (pathlib.Path(path) / DISPATCH_FILE).is_file()


def _check_edges(field: str, edges) -> np.ndarray:
    if field not in DISPATCH_FIELDS:
        raise ValueError(f"dispatch field must be one of {DISPATCH_FIELDS}, got {field!r}")
    try:
        e = np.array([finite_real(f"edges[{i}]", v) for i, v in enumerate(edges)], dtype=np.float64)
    except TypeError:
        raise ValueError(f"edges must be a sequence of numbers, got {edges!r}") from None
    if e.size < 3:
        raise ValueError(f"edges must bound at least two slices (three numbers or more), got {list(e)}")
    if not np.all(np.diff(e) > 0.0):
        raise ValueError(f"edges must increase strictly, got {list(e)}")
    return e


def _task_range(env_id: str, config: dict | None, field: str) -> tuple[float, float]:
    import gymnasium as gym

    import parachute_env  # noqa: F401

    cfg = gym.make(env_id, config=config).unwrapped.config
    rng = cfg.get(_RANGE_KEY[field])
    if rng is None:
        raise ValueError(f"the task {env_id} with config {config} draws no {_RANGE_KEY[field]}: nothing to dispatch on")
    return float(rng[0]), float(rng[1])


def save_dispatch(out, members, edges, *, field: str = "amplitude", env_id: str = "ParachuteGlideGusty-v0",
                  config: dict | None = None, command: str = "") -> pathlib.Path:
    """Write the dispatch folder ``out`` of the policy folders ``members`` (member k flies the
    parachutes whose identified ``field`` lies in ``[edges[k], edges[k + 1])``) for the task
    ``env_id`` with ``config``. Before anything is written, ValueError where a member was not
    trained on exactly that task with ``wind_<field>_range`` narrowed to a range that holds its slice
    (the slice itself, or wider: a generalist may fly a slice; the other keys as
    :func:`agents.training.config_mismatch` compares them), where the outer edges are not the
    task's own range, or where a member is itself a dispatch."""
    from .training import (check_env_id, check_policy_out, config_mismatch, policy_predictor, policy_task,
                           replace_folder, staging_folder)

    check_env_id(env_id)
    e = _check_edges(field, edges)
    members = [pathlib.Path(m) for m in members]
    if len(members) != e.size - 1:
        raise ValueError(f"{e.size} edges bound {e.size - 1} slices, got {len(members)} member policies")
    lo, hi = _task_range(env_id, config, field)
    if not (np.isclose(e[0], lo) and np.isclose(e[-1], hi)):
        raise ValueError(f"the outer edges ({e[0]:g}, {e[-1]:g}) must be the task's {_RANGE_KEY[field]} ({lo:g}, {hi:g})")
    key = _RANGE_KEY[field]
    for k, m in enumerate(members):
        if is_dispatch(m):
            raise ValueError(f"member {m} is a dispatch itself: name policy folders")
        if not (m / "model.zip").is_file() or not (m / "policy.json").is_file():
            raise ValueError(f"member {m} is not a policy folder in the safe format (no model.zip or policy.json; "
                             "scripts/convert_policy.py converts an older one)")
        if policy_predictor(m) is not None:
            raise ValueError(f"member {m} corrects the predictor-corrector, whose rollouts bind to the env: a "
                             "dispatch flies members that read the observations alone")
        trained_id, trained_cfg = policy_task(m)
        own = trained_cfg.get(key, [lo, hi]) if trained_id == env_id else [lo, hi]
        # a member trained on exactly the task, its range narrowed to one that holds its slice
        # (the slice itself, or wider: a generalist may fly a slice)
        differ = config_mismatch(m, env_id, {**(config or {}), key: [float(v) for v in own]})
        if differ:
            raise ValueError(f"member {k} ({m}) was trained on {trained_id} with {trained_cfg}, not on {env_id} with "
                             f"{config or {}} and a {key} narrowed: it differs in {differ}")
        if not (own[0] <= e[k] + 1e-12 and own[1] >= e[k + 1] - 1e-12):
            raise ValueError(f"member {k} ({m}) was trained on {key} {list(own)}, which does not hold its slice "
                             f"[{e[k]:g}, {e[k + 1]:g}]")
    out = check_policy_out(out)
    staging = staging_folder(out)
    try:
        names = []
        for k, m in enumerate(members):
            names.append(f"member{k}")
            shutil.copytree(m, staging / names[-1], ignore=shutil.ignore_patterns("checkpoints", "best_model.zip"))
        spec = {"field": field, "edges": [float(v) for v in e], "members": names}
        (staging / DISPATCH_FILE).write_text(json.dumps(spec, indent=1))
        records = []
        for m in members:
            f = m / "train_args.json"
            records.append(json.loads(f.read_text()) if f.is_file() else None)
        args = {"algo": "dispatch", "env_id": env_id, "env_config": config, "field": field, "edges": spec["edges"],
                "members": [str(m) for m in members], "member_train_args": records, "command": command}
        (staging / "train_args.json").write_text(json.dumps(args, indent=2))
        replace_folder(staging, out)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return out


def load_dispatch(path, config: dict | None = None, env_id: str = "ParachuteGlide-v0", *,
                  trusted: bool = False) -> Callable[[np.ndarray], np.ndarray]:
    """The batched, deterministic policy ``obs (N, 14) -> actions (N, 2)`` of the dispatch folder
    ``path`` (see the module), its members loaded by :func:`agents.training.load_policy` for the
    task ``env_id`` with ``config``. Stateful per parachute, as the identifier is: it takes every
    step's observations in turn. Every member acts on every row (each keeps its own identifier in
    step), so a decision costs the members' sum."""
    import gymnasium as gym

    from .training import load_policy
    from .wind_id import FEATURE_NAMES, WindIdentifier

    path = pathlib.Path(path)
    file = path / DISPATCH_FILE
    spec = json.loads(file.read_text())
    field = spec.get("field")
    try:
        edges = _check_edges(field, spec.get("edges", []))
    except ValueError as exc:
        raise ValueError(f"{file}: {exc}") from None
    names = spec.get("members", [])
    if len(names) != edges.size - 1:
        raise ValueError(f"{file}: {edges.size} edges bound {edges.size - 1} slices, it names {len(names)} members")
    bad = [n for n in names if not (isinstance(n, str) and re.fullmatch(r"member\d+", n) and (path / n).is_dir())]
    if bad:
        raise ValueError(f"{file}: members must be the folder's own member0, member1, ... subfolders, got {bad}")
    from .training import policy_predictor

    for n in names:
        if policy_predictor(path / n) is not None:
            raise ValueError(f"{file}: member {n} corrects the predictor-corrector, whose rollouts bind to the env: a "
                             "dispatch flies members that read the observations alone")
    members = [load_policy(path / n, config=config, env_id=env_id, trusted=trusted) for n in names]
    identifier = WindIdentifier(gym.make(env_id, config=config).unwrapped.config)
    column = FEATURE_NAMES.index(field)
    inner = edges[1:-1]

    def policy(obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, dtype=np.float32)
        if x.ndim != 2:
            raise ValueError(f"a dispatch policy takes a batch of observations (N, 14), got shape {x.shape}")
        value = identifier.update(x.astype(np.float64))[:, column]
        if not np.all(np.isfinite(value)):
            raise ValueError(f"the identified {field} is not finite for rows {np.flatnonzero(~np.isfinite(value))[:8]}: "
                             "check the observations")
        which = np.searchsorted(inner, value, side="right")  # slice k holds [edges[k], edges[k + 1])
        actions = np.stack([np.asarray(m(x), dtype=np.float32) for m in members])
        return actions[which, np.arange(x.shape[0])]

    return policy
