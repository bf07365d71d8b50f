"""A base policy flown alone, its proposals averaged along each descent: how to choose --base-smoothing.

    python scripts/smooth_base.py --policy agents/policies/pilots/GustyOracleDAgger-s3000000 \\
        --env-id ParachuteGlideGusty-v0 --episodes 200 --seed 45000 --alpha 0 0.8 0.9 0.95 0.98

For each ``--alpha``, flies ``--episodes`` episodes from ``--seed`` under the policy folder's own
deterministic actor (an aim residual without a base of its own, e.g. a DAgger student, read by
:func:`agents.training.base_actor`), its proposals averaged by
:class:`agents.wrappers.SmoothedBase` with that weight on the past, as the aim offset of the
guidance it corrects (reading the identified wind where it was trained to): what a residual trained
with ``--base-policy FOLDER --base-smoothing ALPHA`` flies with a zero correction. Alpha 0 is the
policy as it is. Prints the median miss and CEP90 (L) and the failure rate per alpha;
``--env-config`` as in ``scripts/evaluate_agent.py`` (a policy trained for another task is refused). Choose on tuning seeds (45000-45199 in the README),
never on the reported ones.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

import gymnasium as gym
import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import parachute_env  # noqa: E402
from agents.evaluation import evaluate  # noqa: E402
from agents.training import base_actor, config_mismatch, policy_guidance_gains  # noqa: E402
from agents.wind_id import WindIdentifier  # noqa: E402
from agents.wrappers import SmoothedBase, check_base_smoothing, identified, residual_action  # noqa: E402
from parachute_env.guidance import GuidanceController  # noqa: E402
from parachute_env.validate import whole_number  # noqa: E402


def smoothed_controller(folder, alpha: float, config: dict):
    """The batched controller of ``folder``'s actor smoothed with ``alpha``, for the full task ``config``."""
    actor, scale, wind_features = base_actor(folder)
    smooth = SmoothedBase(actor, alpha)
    guidance = GuidanceController(config, **policy_guidance_gains(folder))
    ident = WindIdentifier(config) if wind_features else None

    def controller(obs):
        seen, guided = (obs, obs) if ident is None else identified(ident, obs)
        return residual_action(guidance, guided, np.zeros((len(obs), 2)), 1.0, "aim", scale * smooth(seen))

    return controller


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", type=pathlib.Path, required=True)
    ap.add_argument("--env-id", choices=parachute_env.ENV_IDS, default="ParachuteGlideGusty-v0")
    ap.add_argument("--env-config", type=json.loads, default=None)
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=45000)
    ap.add_argument("--alpha", type=float, nargs="+", default=[0.0, 0.9, 0.95])
    ap.add_argument("--json", type=pathlib.Path)
    args = ap.parse_args(argv)
    try:
        whole_number("--episodes", args.episodes, 1)
        whole_number("--seed", args.seed, 0)
        base_actor(args.policy)
    except ValueError as exc:
        ap.error(str(exc))
    for a in args.alpha:
        try:
            check_base_smoothing(a)
        except ValueError as exc:
            ap.error(f"--alpha: {exc}")
    if args.env_config is not None and not isinstance(args.env_config, dict):
        ap.error(f"--env-config must be a JSON object, got {args.env_config!r}")
    differ = config_mismatch(args.policy, args.env_id, args.env_config)
    if differ:
        ap.error(f"--policy {args.policy} was trained for another task than {args.env_id} with {args.env_config or {}} "
                 f"(it differs in {differ})")
    full = gym.make(args.env_id, config=args.env_config).unwrapped.config
    out = {}
    for a in args.alpha:
        d = evaluate(smoothed_controller(args.policy, a, full), args.episodes, args.seed, args.env_config,
                     env_id=args.env_id).to_dict()
        out[str(a)] = {k: d[k] for k in ("median_miss", "cep90", "failure_rate")}
        print(f"alpha {a:<5g} median miss {d['median_miss']:.3f} L  CEP90 {d['cep90']:.3f} L  "
              f"failures {100 * d['failure_rate']:.1f} %", flush=True)
    if args.json is not None:
        args.json.write_text(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
