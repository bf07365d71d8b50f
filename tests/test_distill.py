"""The planner as a teacher of a wind-feature residual policy, and DAgger (agents.distill)."""

import gymnasium as gym
import numpy as np
import pytest

import parachute_env  # noqa: F401
from agents.planner import Planner
from agents.wind_id import WindIdentifier, wind_ahead
from agents.wrappers import ResidualGuidanceVector

GUSTY = "ParachuteGlideGusty-v0"


def test_wind_ahead_is_the_mean_of_the_law_over_the_height_left():
    from scipy.integrate import quad

    m, s, c, h, omega = 1.0, 0.17, -0.05, 37.0, 0.41
    law = lambda y: m + s * np.cos(omega * y) + (c / omega) * np.sin(omega * y)  # noqa: E731
    assert wind_ahead(m, s, c, h, omega) == pytest.approx(quad(law, 0.0, h)[0] / h, rel=1e-12)
    # omega -> 0: the linear extrapolation m + s + c h / 2.
    assert wind_ahead(m, s, c, h, 1e-9) == pytest.approx(m + s + c * h / 2, rel=1e-9)


def test_identified_guidance_plan_is_the_residual_action_of_a_wind_feature_policy():
    """With guidance_wind="identified" an aim offset o of the planner is the action o / scale of a
    wind-feature aim residual: flying the recorded plans through ResidualGuidanceVector gives the
    planner's own env actions and landings."""
    n, scale, seed = 3, 6.0, 61500
    a = gym.make_vec(GUSTY, num_envs=n, vectorization_mode="vector_entry_point")
    planner = Planner(wind="identified", guidance_wind="identified", max_offset=scale, candidates=8, iterations=1,
                      first_iterations=2).bind(a)
    b = ResidualGuidanceVector(gym.make_vec(GUSTY, num_envs=n, vectorization_mode="vector_entry_point"), scale, "aim",
                               wind_features=True)
    oa, _ = a.reset(seed=seed)
    ob, _ = b.reset(seed=seed)
    done = np.zeros(n, bool)
    moved = False
    for _ in range(400):
        u = planner(oa)
        plan = planner.plan
        moved |= bool(np.any(plan != 0.0))
        oa, _, ta, tra, ia = a.step(u)
        ob, _, tb, trb, ib = b.step((plan / scale).astype(np.float64))
        np.testing.assert_allclose(ob[:, :14], oa, atol=1e-6)
        ended = (ta | tra) & ~done
        np.testing.assert_array_equal(ta | tra, tb | trb)
        if ended.any():
            np.testing.assert_allclose(ib["landing_point"][ended], ia["landing_point"][ended], atol=1e-6)
        done |= ended
        if done.all():
            break
    assert done.all() and moved
    with pytest.raises(ValueError, match="needs wind=\"identified\""):
        Planner(guidance_wind="identified")
    with pytest.raises(ValueError, match="guidance_wind must be one of"):
        Planner(wind="identified", guidance_wind="true")


def test_collect_labels_every_step_with_the_planner_offset_over_scale():
    from agents.distill import collect

    scale = 5.0
    data = collect(None, 3, 61600, env_id=GUSTY, scale=scale, beta=1.0,
                   planner_kwargs={"candidates": 8, "iterations": 1, "first_iterations": 2})
    assert data["obs"].shape[1] == 17 and data["obs"].shape[0] == data["label"].shape[0] > 3 * 50
    assert np.all(np.abs(data["label"]) <= 1.0) and np.any(data["label"] != 0.0)
    assert data["teacher"].all() and np.all(np.isfinite(data["miss"]))
    # The teacher lands near its targets (a small search): the labels are worth imitating.
    assert np.median(data["miss"]) < 0.1
    # With the landing's Jacobians: the same flights and labels (probes draw nothing), one
    # finite 2 x 2 Jacobian per sample but where a probe could not land.
    probed = collect(None, 3, 61600, env_id=GUSTY, scale=scale, beta=1.0, sensitivity_delta=0.2,
                     planner_kwargs={"candidates": 8, "iterations": 1, "first_iterations": 2})
    np.testing.assert_array_equal(probed["label"], data["label"])
    assert probed["jac"].shape == (len(data["obs"]), 2, 2)
    assert np.isfinite(probed["jac"]).all(axis=(1, 2)).mean() > 0.9
    # label="decisions": only the steps where the planner has just planned (it flies the baseline
    # on step 0 and plans from step 1, every replan_every = 4 steps), with the same labels there.
    decided = collect(None, 3, 61600, env_id=GUSTY, scale=scale, beta=1.0, label="decisions",
                      planner_kwargs={"candidates": 8, "iterations": 1, "first_iterations": 2})
    assert np.all(decided["step"] % 4 == 1)
    at = np.isin(data["step"], decided["step"]) & (data["step"] % 4 == 1)
    np.testing.assert_array_equal(decided["label"], data["label"][at])
    np.testing.assert_array_equal(decided["miss"], data["miss"])
    with pytest.raises(ValueError, match="label must be one of"):
        collect(None, 1, 61600, env_id=GUSTY, scale=scale, beta=1.0, label="all")


def test_sensitivity_is_the_landings_derivative_flown_in_the_env():
    """Planner.sensitivity against the env itself: replay the planner's first steps, then fly the
    guidance toward target + plan +- delta along each axis to the ground; the central difference of
    the env's landing points is the planner's Jacobian (true wind: its rollouts are the flight)."""
    from agents.heuristic import GuidanceController

    seed, k, delta = 61900, 6, 0.3
    env = gym.make("ParachuteGlide-v0")
    planner = Planner(candidates=8, iterations=1, first_iterations=2).bind(env)
    obs, _ = env.reset(seed=seed)
    actions = []
    for _ in range(k):
        u = planner(obs)
        actions.append(u)
        obs, *_ = env.step(u)
    plan, jac = planner.plan[0], planner.sensitivity(delta=delta)[0]
    rollouts = planner.compute_per_decision()["rollouts"]
    guidance = GuidanceController(env.unwrapped.config)
    landing = {}
    for b in range(2):
        for sign in (1.0, -1.0):
            offset = plan + sign * delta * np.eye(2)[b]
            e = gym.make("ParachuteGlide-v0")
            o, _ = e.reset(seed=seed)
            for u in actions:
                o, *_ = e.step(u)
            for _ in range(1000):
                g = o.astype(np.float64)
                g[9:11] -= offset  # aim at target + offset
                o, _, term, trunc, info = e.step(guidance(g[None])[0])
                if term or trunc:
                    break
            assert info["termination_reason"] == "landed"
            landing[b, sign] = info["landing_point"]
    fd = np.stack([(landing[b, 1.0] - landing[b, -1.0]) / (2 * delta) for b in range(2)], axis=1)
    np.testing.assert_allclose(jac, fd, atol=1e-6)
    # Well away from the edge of the reach the landing follows the aim point about one for one.
    assert 0.5 < abs(np.linalg.det(jac)) < 2.0
    # Probes are not decisions: the planner's compute per decision is unchanged.
    assert planner.compute_per_decision()["rollouts"] == rollouts and planner.probe_rollouts == 4
    with pytest.raises(ValueError, match="delta must be"):
        planner.sensitivity(delta=float("nan"))


def test_landing_loss_ignores_offset_errors_that_do_not_move_the_landing():
    """fit with a Jacobian of rank one (the landing moves with the offset's x only) and no offset
    weight: the x error is fitted away, the y error is left as it was; with the identity it is the
    offset loss, step for step."""
    import torch

    from agents.distill import DistillConfig, _new_student, fit

    rng = np.random.default_rng(61950)
    cfg = DistillConfig(scale=5.0, net_arch=(16,))
    obs = rng.normal(size=(512, 17)).astype(np.float32)
    label = np.clip(0.1 * obs[:, :2] + 0.3, -1, 1).astype(np.float32)
    kw = dict(steps=300, batch_size=128, learning_rate=3e-3, scale=5.0, huber_delta=0.25, seed=1)

    def fitted(jac, weight=0.0):
        model, norm = _new_student(cfg, 3)
        fit(model, norm, obs, label, jac=jac, offset_weight=weight, **kw)
        with torch.no_grad():
            from agents.distill import _mean_action
            return _mean_action(model.policy, torch.as_tensor(obs)).numpy()

    model0, _ = _new_student(cfg, 3)
    with torch.no_grad():
        from agents.distill import _mean_action
        start = _mean_action(model0.policy, torch.as_tensor(obs)).numpy()
    rank1 = np.tile(np.diag([1.0, 0.0]).astype(np.float32), (512, 1, 1))
    got = fitted(rank1)
    err0, err = np.abs(start - label).mean(axis=0), np.abs(got - label).mean(axis=0)
    assert err[0] < 0.1 * err0[0]  # fitted along x
    assert err[1] > 0.7 * err0[1]  # left alone along y
    # The identity Jacobian with zero offset weight is the offset loss itself.
    eye = np.tile(np.eye(2, dtype=np.float32), (512, 1, 1))
    np.testing.assert_allclose(fitted(eye), fitted(None), atol=1e-6)
    # A non-finite Jacobian counts by its offset error: all-NaN is the offset loss too.
    np.testing.assert_allclose(fitted(np.full((512, 2, 2), np.nan, np.float32)), fitted(None), atol=1e-6)
    with pytest.raises(ValueError, match="jac must have shape"):
        fitted(np.zeros((3, 2, 2), np.float32))
    with pytest.raises(ValueError, match="loss must be one of"):
        DistillConfig(loss="miss")


PLANNER = (("candidates", 8), ("iterations", 1), ("first_iterations", 2))


@pytest.fixture(scope="module")
def student(tmp_path_factory):
    """A tiny DAgger run (4 episodes per iteration, one DAgger iteration)."""
    from agents.distill import DistillConfig, distill

    tmp = tmp_path_factory.mktemp("distill")
    cfg = DistillConfig(scale=5.0, iterations=1, episodes=4, fit_steps=400, batch_size=256, workers=1, planner=PLANNER)
    out = distill(tmp / "student", cfg, seed=61700, command="test", log=lambda _: None, data_dir=tmp / "data")
    assert sorted(p.name for p in (tmp / "data").iterdir()) == ["iteration0.npz", "iteration1.npz", "student0", "student1"]
    return out


@pytest.mark.slow
def test_a_rerun_reads_its_samples_and_students_back(student, tmp_path, monkeypatch):
    """The same settings and data folder again: nothing is flown or fitted, and the policy written
    is the first run's (same weights, same statistics); other settings refit."""
    import json

    import agents.distill as distill_mod
    from agents.distill import DistillConfig, distill
    from agents.training import _load_model_safely

    def refuse(*args, **kwargs):
        raise AssertionError("flown or fitted again")

    monkeypatch.setattr(distill_mod, "_collect_parallel", refuse)
    monkeypatch.setattr(distill_mod, "fit", refuse)
    cfg = DistillConfig(scale=5.0, iterations=1, episodes=4, fit_steps=400, batch_size=256, workers=1, planner=PLANNER)
    again = distill(tmp_path / "again", cfg, seed=61700, command="test", log=lambda _: None,
                    data_dir=student.parent / "data")
    a, b = (json.loads((d / "policy.json").read_text()) for d in (student, again))
    assert a == b
    wa, wb = (_load_model_safely(d / "model.zip", a).policy.state_dict() for d in (student, again))
    assert all(np.array_equal(wa[k].numpy(), wb[k].numpy()) for k in wa)
    history = json.loads((again / "train_args.json").read_text())["history"]
    assert [h["loss"] for h in history] == [h["loss"] for h in json.loads((student / "train_args.json").read_text())["history"]]
    with pytest.raises(AssertionError, match="flown or fitted again"):  # other settings: made again
        distill(tmp_path / "other", DistillConfig(scale=5.0, iterations=1, episodes=4, fit_steps=401, batch_size=256,
                                                  workers=1, planner=PLANNER),
                seed=61700, command="test", log=lambda _: None, data_dir=student.parent / "data")


@pytest.mark.slow
def test_distill_writes_a_policy_folder_that_fits_its_labels(student):
    """The folder loads as a wind-feature residual and its actions track the planner's labels on
    the samples it was fitted on better than the zero (baseline) action."""
    from agents.distill import DistillConfig
    from agents.training import config_mismatch, load_policy
    import json

    planner, out = PLANNER, student
    spec = json.loads((out / "residual.json").read_text())
    assert spec == {"residual_scale": 5.0, "residual_mode": "aim", "wind_features": True}
    record = json.loads((out / "train_args.json").read_text())
    assert record["algo"] == "dagger" and [h["iteration"] for h in record["history"]] == [0, 1]
    assert config_mismatch(out, GUSTY) == []
    policy = load_policy(out, env_id=GUSTY)
    assert policy(np.zeros((2, 14), np.float32)).shape == (2, 2)
    # Iteration 0's samples again (same seeds, same planner seed): the fitted residual is closer to
    # the labels than the baseline's zero action.
    from agents.distill import collect
    from agents.training import _load_model_safely

    data = collect(None, 4, 61700, env_id=GUSTY, scale=5.0, beta=1.0, planner_kwargs=dict(planner))
    norm = json.loads((out / "policy.json").read_text())
    model = _load_model_safely(out / "model.zip", norm)
    stats = norm["normalization"]
    x = np.clip((data["obs"] - np.array(stats["obs_mean"])) / np.sqrt(np.array(stats["obs_var"]) + stats["epsilon"]),
                -stats["clip_obs"], stats["clip_obs"]).astype(np.float32)
    pred, _ = model.predict(x, deterministic=True)
    assert np.mean((pred - data["label"]) ** 2) < 0.5 * np.mean(data["label"] ** 2)
    with pytest.raises(ValueError, match="beta must be a probability"):
        DistillConfig(beta=1.5)
    with pytest.raises(ValueError, match="unknown env id"):
        DistillConfig(env_id="ParachuteGlideNope-v0")
    with pytest.raises(ValueError, match="scale"):
        DistillConfig(scale=float("nan"))


@pytest.mark.slow
def test_training_starts_from_a_student_folder(student, tmp_path):
    """--init-policy: the run starts from the student's weights and statistics (a step size of
    1e-12 leaves them in place over one update), and a folder of another set-up is refused."""
    import json

    from agents.training import _load_model_safely, train

    common = dict(n_envs=4, seed=61800, env_id=GUSTY, residual_scale=5.0, residual_mode="aim", reward="landing",
                  wind_features=True, init_policy=student)
    hp = {"n_steps": 8, "batch_size": 32, "n_epochs": 1, "learning_rate": 1e-12,
          "policy_kwargs": {"net_arch": [256, 256]}}
    model, env = train("ppo", 32, hyperparams=hp, **common)
    record = json.loads((student / "policy.json").read_text())
    start = _load_model_safely(student / "model.zip", record)
    x = np.random.default_rng(0).standard_normal((16, 17)).astype(np.float32)
    np.testing.assert_allclose(model.predict(x, deterministic=True)[0], start.predict(x, deterministic=True)[0],
                               atol=1e-6)
    np.testing.assert_allclose(env.obs_rms.mean, record["normalization"]["obs_mean"], rtol=1e-6, atol=1e-9)
    with pytest.raises(ValueError, match="residual"):
        train("ppo", 32, hyperparams=hp, **{**common, "residual_scale": 1.0})
    with pytest.raises(ValueError, match="another network"):
        train("ppo", 32, hyperparams={**hp, "policy_kwargs": {"net_arch": [8]}}, **common)
    with pytest.raises(ValueError, match="is a ppo policy"):
        train("sac", 32, hyperparams={"learning_starts": 0}, **common)


@pytest.mark.slow
def test_a_residual_student_learns_the_teachers_correction_of_its_base(student, tmp_path):
    """base_policy: each sample gains the base's action (two columns, the base read on the first
    17), and its label is the planner's offset minus the base's. Without teacher_prior the teacher
    is the planner of a collect without a base at the base's scale (same seeds, same search), so
    label * scale + base offset is that collect's offset wherever the correction is inside the
    bound. A distilled residual loads with its base kept inside its folder."""
    import json

    from agents.distill import DistillConfig, collect, distill
    from agents.training import base_actor, load_policy

    kw = dict(env_id=GUSTY, beta=1.0, planner_kwargs=dict(PLANNER))
    full = collect(None, 3, 61900, scale=5.0, **kw)
    res = collect(None, 3, 61900, scale=1.0, base_policy=str(student), **kw)
    actor, base_scale, _ = base_actor(student)
    assert base_scale == 5.0 and res["obs"].shape == (len(full["obs"]), 19)
    np.testing.assert_array_equal(res["obs"][:, :17], full["obs"])
    np.testing.assert_allclose(res["obs"][:, 17:], actor(res["obs"][:, :17]), atol=1e-6)
    inside = np.all(np.abs(res["label"]) < 1.0, axis=1) & np.all(np.abs(full["label"]) < 1.0, axis=1)
    assert inside.sum() > 20
    np.testing.assert_allclose((res["label"] * 1.0 + base_scale * res["obs"][:, 17:])[inside],
                               (full["label"] * 5.0)[inside], atol=1e-4)
    # teacher_prior: the search starts from the base's proposal, and still lands (small search).
    seeded = collect(None, 3, 61900, scale=1.0, base_policy=str(student), teacher_prior=True, **kw)
    assert np.median(seeded["miss"]) < 0.1
    cfg = DistillConfig(scale=1.0, iterations=0, episodes=2, fit_steps=50, batch_size=64, workers=1, planner=PLANNER,
                        base_policy=str(student), teacher_prior=True)
    out = distill(tmp_path / "resid", cfg, seed=61950, command="test", log=lambda _: None)
    spec = json.loads((out / "residual.json").read_text())
    assert spec["residual_scale"] == 1.0 and spec.get("base") and (out / "base" / "model.zip").is_file()
    assert load_policy(out, env_id=GUSTY)(np.zeros((2, 14), np.float32)).shape == (2, 2)
    with pytest.raises(ValueError, match="teacher_prior seeds the teacher"):
        DistillConfig(teacher_prior=True)
    import pathlib

    repo = pathlib.Path(__file__).resolve().parents[1]
    with pytest.raises(ValueError, match="must read the identified wind"):
        DistillConfig(base_policy=repo / "agents" / "policies" / "runs" / "v0-ppo-s100000")
    assert isinstance(DistillConfig(base_policy=pathlib.Path(student)).base_policy, str)
    with pytest.raises(ValueError, match="not a policy folder"):
        DistillConfig(base_policy=str(tmp_path / "nothing"))


@pytest.mark.slow
def test_holdout_splits_by_episode_and_measures_the_landing_error(student, tmp_path):
    """holdout: every every-th episode's samples are held out whole; the zero action's error is
    |J (0 - scale * label)| per sample, computed here from the samples; a student fitted hard on
    few episodes errs less on them than the zero action does. Bad input is named."""
    from agents.distill import DistillConfig, distill, holdout

    cfg = DistillConfig(scale=5.0, iterations=0, episodes=6, fit_steps=300, batch_size=128, workers=1, planner=PLANNER,
                        loss="landing")
    distill(tmp_path / "s", cfg, seed=62000, command="test", log=lambda _: None, data_dir=tmp_path / "data")
    out = holdout(tmp_path / "data", cfg, every=3, seed=1)
    with np.load(tmp_path / "data" / "iteration0.npz") as d:
        ep, label, jac = d["episode"], d["label"], d["jac"]
    held = ep % 3 == 0
    assert out["episodes_held_out"] == np.unique(ep[held]).size == 2 and out["episodes_fitted"] == 4
    assert out["samples_fitted"] == int((~held).sum())
    J = np.where(np.isfinite(jac).all(axis=(1, 2))[:, None, None], jac, np.eye(2))
    zero = np.hypot(*np.einsum("nab,nb->na", J[held], -5.0 * label[held]).T)
    assert out["zero_action_held_out"]["median"] == pytest.approx(np.median(zero), rel=1e-5)
    assert out["fitted"]["median"] < np.median(np.hypot(*np.einsum("nab,nb->na", J, -5.0 * label).T)[~held])
    half = holdout(tmp_path / "data", cfg, every=3, fraction=0.5, seed=1)
    assert half["episodes_fitted"] == 2
    with pytest.raises(ValueError, match="fraction must be in"):
        holdout(tmp_path / "data", cfg, fraction=1.5)
    with pytest.raises(ValueError, match="no Jacobians"):
        holdout(student.parent / "data", cfg)
    with pytest.raises(ValueError, match="no samples"):
        holdout(tmp_path / "nothing", cfg)
    with pytest.raises(ValueError, match="collected with other settings than cfg's: scale 5.0"):
        holdout(tmp_path / "data", DistillConfig(scale=2.0, loss="landing", planner=PLANNER))
    with pytest.raises(ValueError, match="leaves no episode out"):
        holdout(tmp_path / "data", cfg, every=7)  # seeds 62000-62005: none is a multiple of 7
    with pytest.raises(ValueError, match="loss='landing'"):
        holdout(tmp_path / "data", DistillConfig(scale=5.0, planner=PLANNER))


@pytest.mark.slow
def test_teacher_agreement_is_zero_for_one_teacher_seed_and_names_bad_input():
    """The same planner seed twice plans the same first decisions (the planner is seeded, the states
    are the same): every difference is zero. Two seeds plan the states' solutions, which agree on
    most episodes of a small search only up to its tolerance."""
    from agents.distill import DistillConfig, teacher_agreement

    cfg = DistillConfig(scale=5.0, planner=PLANNER)
    same = teacher_agreement(cfg, 4, 62100, teacher_seeds=(3, 3))
    assert same["offset_difference"] == {"median": 0.0, "p90": 0.0}
    assert same["landing_difference"] == {"median": 0.0, "p90": 0.0}
    other = teacher_agreement(cfg, 4, 62100, teacher_seeds=(3, 4))
    assert other["offset_difference"]["p90"] > 0.0 and np.isfinite(other["landing_difference"]["p90"])
    assert other["offset_difference"]["median"] <= 2 * 5.0 * np.sqrt(2)  # within the plans' bound
    with pytest.raises(ValueError, match="two planner seeds"):
        teacher_agreement(cfg, 4, 62100, teacher_seeds=(1,))
    with pytest.raises(ValueError, match="episodes"):
        teacher_agreement(cfg, 0, 62100)
