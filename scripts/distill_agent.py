"""Distil the identified-wind planner into a policy network by DAgger (agents.distill).

    python scripts/distill_agent.py --seed 300000 --out agents/policies/runs/GustyDAgger-s300000

Writes the policy folder OUT (model.zip, policy.json, residual.json, train_args.json with the
command, every iteration's loss, the teacher's and the student's median miss and the wall time),
loaded and evaluated like every shipped policy:

    python scripts/evaluate_agent.py --env-id ParachuteGlideGusty-v0 --policy OUT --episodes 200 --seed 45000

Episode seeds: iteration k flies seeds SEED + 100000 k + i (i < --episodes); keep them apart from
the seeds you evaluate on.

``--holdout K`` (with ``--data``, the same settings otherwise) flies nothing: it fits a new student
on the samples of iterations 0 .. K-1 kept there, leaving every tenth episode out, and prints the
first-order landing error of its offsets on the fitted and on the held-out samples, beside the zero
action's (agents.distill.holdout): is the student short of episodes, or of fitting?
``--teacher-agreement N`` flies N episodes to the teacher's first decision twice, with two planner
seeds, and prints how far the two plans differ (agents.distill.teacher_agreement).
"""

from __future__ import annotations

import argparse
import pathlib
import shlex
import sys

import parachute_env


def main(argv=None):
    from agents.distill import DistillConfig, distill
    from agents.training import check_policy_out

    d = DistillConfig()
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env-id", choices=parachute_env.ENV_IDS, default=d.env_id)
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--out", type=pathlib.Path, default=None, help="the policy folder to write (not with --holdout)")
    ap.add_argument("--scale", type=float, default=d.scale, help="L per unit action (the teacher planner's max_offset; with --base-policy, the residual's "
                         "bound, and the teacher's is the base's scale)")
    ap.add_argument("--iterations", type=int, default=d.iterations, help="DAgger iterations after the planner-flown one")
    ap.add_argument("--episodes", type=int, default=d.episodes, help="episodes per iteration")
    ap.add_argument("--beta", type=float, default=d.beta, help="planner-flown fraction of iteration 1 (halved after)")
    ap.add_argument("--net-arch", type=int, nargs="+", default=list(d.net_arch))
    ap.add_argument("--fit-steps", type=int, default=d.fit_steps, help="gradient steps per fit")
    ap.add_argument("--huber-delta", type=float, default=d.huber_delta, help="L: the fit's Huber loss threshold")
    ap.add_argument("--loss", choices=("offset", "landing"), default=d.loss,
                    help="fit the aim offset, or the landing error it causes (the planner's Jacobian)")
    ap.add_argument("--sensitivity-delta", type=float, default=d.sensitivity_delta,
                    help="L: finite-difference step of the landing's Jacobian (--loss landing)")
    ap.add_argument("--offset-weight", type=float, default=d.offset_weight,
                    help="--loss landing: weight of the offset error beside the landing error")
    ap.add_argument("--label", choices=("every_step", "decisions"), default=d.label,
                    help="a sample every control step, or only where the planner has just planned")
    ap.add_argument("--planner-replan-every", type=int, default=None,
                    help="control steps between the teacher's decisions (default: the planner's, 4)")
    ap.add_argument("--data", type=pathlib.Path, default=None,
                    help="folder for each iteration's samples; a rerun with the same settings reads them (resume)")
    ap.add_argument("--batch-size", type=int, default=d.batch_size)
    ap.add_argument("--learning-rate", type=float, default=d.learning_rate)
    ap.add_argument("--workers", type=int, default=d.workers, help="collection processes (one per core)")
    ap.add_argument("--planner-candidates", type=int, default=16)
    ap.add_argument("--planner-iterations", type=int, default=2)
    ap.add_argument("--planner-first-iterations", type=int, default=4)
    ap.add_argument("--planner-first-candidates", type=int, default=None,
                    help="candidates of an episode's first search (default: --planner-candidates)")
    ap.add_argument("--base-policy", default=None,
                    help="a frozen student (policy folder): the new student learns the teacher's correction of "
                         "it, flown as train_agent.py --base-policy flies one (--scale is then the correction's)")
    ap.add_argument("--teacher-prior", action="store_true",
                    help="start the teacher's search from the base policy's proposal (a lean planner's way)")
    ap.add_argument("--holdout", type=int, default=None, metavar="K",
                    help="fly nothing: fit on the samples of iterations 0..K-1 in --data, every tenth episode "
                         "held out, and print the landing errors (needs --loss landing)")
    ap.add_argument("--holdout-fraction", type=float, default=1.0,
                    help="--holdout: the fraction of the other episodes fitted on (to see how the error scales)")
    ap.add_argument("--teacher-agreement", type=int, default=None, metavar="N",
                    help="fly nothing but N episodes to the teacher's first decision, twice, with two teacher "
                         "seeds, and print how far their plans differ (are the labels a function of the state?)")
    args = ap.parse_args(argv)
    if args.holdout is None and args.teacher_agreement is None and args.out is None:
        ap.error("--out is required (the policy folder to write)")
    if args.holdout is not None and (args.data is None or args.loss != "landing"):
        ap.error("--holdout reads the samples of a --loss landing run: give --data DIR and --loss landing")
    teacher = (("candidates", args.planner_candidates), ("iterations", args.planner_iterations),
               ("first_iterations", args.planner_first_iterations))
    if args.planner_first_candidates is not None:
        teacher += (("first_candidates", args.planner_first_candidates),)
    if args.planner_replan_every is not None:
        teacher += (("replan_every", args.planner_replan_every),)
    try:
        cfg = DistillConfig(env_id=args.env_id, scale=args.scale, iterations=args.iterations, episodes=args.episodes,
                            beta=args.beta, net_arch=tuple(args.net_arch), fit_steps=args.fit_steps,
                            huber_delta=args.huber_delta, loss=args.loss, label=args.label,
                            sensitivity_delta=args.sensitivity_delta, offset_weight=args.offset_weight,
                            batch_size=args.batch_size, learning_rate=args.learning_rate, workers=args.workers,
                            planner=teacher, base_policy=args.base_policy, teacher_prior=args.teacher_prior)
        if args.holdout is None and args.teacher_agreement is None:
            check_policy_out(args.out)
    except ValueError as exc:
        ap.error(str(exc))
    if args.teacher_agreement is not None:
        import json

        from agents.distill import teacher_agreement

        try:
            result = teacher_agreement(cfg, args.teacher_agreement, args.seed)
        except ValueError as exc:
            ap.error(str(exc))
        print(json.dumps(result, indent=1))
        return result
    if args.holdout is not None:
        import json

        from agents.distill import holdout

        try:
            result = holdout(args.data, cfg, iterations=args.holdout, fraction=args.holdout_fraction, seed=args.seed)
        except ValueError as exc:
            ap.error(str(exc))
        print(json.dumps(result, indent=1))
        return result
    command = "python scripts/distill_agent.py " + " ".join(shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))
    distill(args.out, cfg, seed=args.seed, command=command, data_dir=args.data)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
