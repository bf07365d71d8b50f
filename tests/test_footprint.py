"""Tests of stochastic.footprint: in-process vs Dask equivalence, a worker killed mid-run, streaming
against the samples, the calm-air closed form, the documented seed protocol, and bad input."""

import math
import re
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import agents  # noqa: F401  (registers the controllers "planner", "predictor" and policy folders)
from parachute_env import GlideParams
from parachute_env.dynamics import X1, initial_state
from parachute_env.simulate import Status, default_max_time, descend
from parachute_env.wind import AltitudePeriodicWind
from stochastic.beta import BetaLaw
from stochastic.footprint import (
    STATUS_NAMES,
    Fixed,
    FootprintInputs,
    Normal,
    Uniform,
    landing_footprint,
    plot_footprint,
)

ROOT = Path(__file__).resolve().parents[1]
# Every input random, so the equivalence tests cover every draw and both per-trajectory paths
# (a list of winds, a list of GlideParams).
RANDOM = FootprintInputs(theta0=Uniform(-0.3, 0.3), x0=Normal(0.0, 1.0), y0=Uniform(-2.0, 2.0),
                         wind_mean=Uniform(0.5, 1.5), wind_amplitude=Uniform(0.0, 0.3), wind_omega=Uniform(0.05, 0.5),
                         wind_phase=Uniform(0.0, 2 * math.pi), CNalpha=Uniform(0.4, 0.7))
CALM = {"wind_mean": Fixed(0.0), "wind_amplitude": Fixed(0.0)}


@pytest.fixture(scope="module")
def cluster():
    pytest.importorskip("distributed")
    from stochastic.footprint import local_cluster

    before = {k: os.environ.get(k) for k in ("NUMBA_NUM_THREADS", "PYTHONPATH")}
    c, client = local_cluster(2, cores=4)
    assert {k: os.environ.get(k) for k in before} == before  # set for the workers only
    with c, client:
        yield c, client


@pytest.fixture
def own_cluster():
    """A cluster of two workers for one test alone: a worker killed on it may stay dead (its
    nanny restarted it and then closed for good once, likely the race of dask/distributed#7312),
    which must not leave the module's shared cluster one worker short for the tests after it."""
    pytest.importorskip("distributed")
    from stochastic.footprint import local_cluster

    c, client = local_cluster(2, cores=4)
    with c, client:
        yield c, client


@pytest.mark.slow
def test_local_cluster_workers_share_the_cores(cluster):
    _, client = cluster
    # Two workers on 4 cores: a numba pool of 2 threads each, and the package importable from here.
    seen = client.run(lambda: (os.environ.get("NUMBA_NUM_THREADS"), __import__("stochastic").__file__))
    assert len(seen) == 2
    for threads, path in seen.values():
        assert threads == "2" and Path(path).resolve().parents[1] == ROOT


def _same(a, b):
    np.testing.assert_array_equal(a.x, b.x)  # NaN == NaN for assert_array_equal
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.status, b.status)
    assert a.counts == b.counts


# --- equivalence and reproducibility -----------------------------------------------------------------

@pytest.mark.slow
def test_two_workers_bit_identical_to_in_process(cluster):
    _, client = cluster
    kw = {"seed": 11, "chunk_size": 300, "inputs": RANDOM}
    local = landing_footprint(1000, **kw)
    remote = landing_footprint(1000, client=client, **kw)
    _same(local, remote)
    assert len(set(remote.chunk_workers)) == 2  # both workers took part
    assert sum(local.counts.values()) == 1000
    # Streaming: the merge (integer histograms, fsum of per-chunk sums) does not depend on arrival order.
    ls = landing_footprint(1000, streaming=True, bins=40, **kw)
    rs = landing_footprint(1000, streaming=True, bins=40, client=client, **kw)
    np.testing.assert_array_equal(ls.hist, rs.hist)
    np.testing.assert_array_equal(ls.summary.mean, rs.summary.mean)
    np.testing.assert_array_equal(ls.summary.cov, rs.summary.cov)
    assert (ls.summary.cep50, ls.summary.cep90) == (rs.summary.cep50, rs.summary.cep90)


def test_seed_reproducible_and_seeds_differ():
    kw = {"chunk_size": 150, "inputs": RANDOM}
    a, b = landing_footprint(400, seed=5, **kw), landing_footprint(400, seed=5, **kw)
    _same(a, b)
    c = landing_footprint(400, seed=6, **kw)
    assert not np.any(a.x == c.x)
    # A SeedSequence object can be passed twice: the call does not consume its children, and its
    # chunks never share a stream with children the caller spawns from it for other uses.
    ss = np.random.SeedSequence(5)
    mine = ss.spawn(2)
    _same(landing_footprint(400, seed=ss, **kw), landing_footprint(400, seed=ss, **kw))
    chunk0 = np.random.SeedSequence(5, spawn_key=(2**32 - 1,)).spawn(1)[0]
    ours = np.random.default_rng(chunk0).random(4)
    assert not any(np.array_equal(ours, np.random.default_rng(m).random(4)) for m in mine)


def test_streaming_quantiles_and_moments_are_robust():
    # More than half of the landings outside a tight extent: CEP is infinite (with a warning), not NaN.
    with pytest.warns(RuntimeWarning):
        fp = landing_footprint(1000, seed=1, chunk_size=500, streaming=True, extent=((94.0, 94.05), (-1.0, 1.0)))
    assert fp.hist_outside > 500 and math.isinf(fp.summary.cep50)
    # An extent centred far from the landings: central moment sums do not cancel.
    inputs = FootprintInputs(theta0=Fixed(0.0), x0=Normal(0.0, 1e-3), y0=Uniform(-1e-3, 1e-3), **CALM)
    ref = landing_footprint(2000, seed=3, chunk_size=700, inputs=inputs)
    m = ref.summary.mean[0]
    far = landing_footprint(2000, seed=3, chunk_size=700, inputs=inputs, streaming=True,
                            extent=((m - 2000.0, m + 0.01), (-0.01, 0.01)))
    assert far.hist_outside == 0
    np.testing.assert_allclose(far.summary.cov, ref.summary.cov, rtol=1e-9, atol=1e-18)


def test_documented_seed_protocol_and_per_drop_cnalpha():
    """Chunk i draws from default_rng(SeedSequence(seed).spawn(n_chunks)[i]) in the field order; each
    drop is then an ordinary descent with its own GlideParams, checked one by one."""
    inputs = FootprintInputs(theta0=BetaLaw(2, 2, 0.0, math.radians(10.0)), CNalpha=Uniform(0.36, 0.8))
    fp = landing_footprint(250, seed=21, chunk_size=100, inputs=inputs)
    children = np.random.SeedSequence(21).spawn(3)
    for i, j in ((0, 0), (1, 57), (2, 49)):
        rng = np.random.default_rng(children[i])
        size = (100, 100, 50)[i]
        theta0 = 0.0 + math.radians(10.0) * rng.beta(3.0, 3.0, size)
        cn = rng.uniform(0.36, 0.8, size)
        p = GlideParams(CNalpha=cn[j])
        d = descend(initial_state(theta0[j:j + 1], p), p, AltitudePeriodicWind(1.0, 0.1, 0.1, 0.0),
                    max_time=default_max_time(0.0, 60.0, p))  # the footprint's own default
        assert d.status[0] == Status.LANDED
        assert fp.x[100 * i + j] == d.x_land[0, X1]
    # The C_Nalpha spread matters: the footprint is far wider than with C_Nalpha fixed.
    fixed = landing_footprint(250, seed=21, chunk_size=100, inputs=FootprintInputs(theta0=inputs.theta0))
    assert fp.summary.cov[0, 0] > 4 * fixed.summary.cov[0, 0]


def test_chunk_size_changes_the_samples_not_the_law():
    """Another chunk size gives another (equally valid) ensemble: samples differ, statistics agree
    within the Monte Carlo error (5 standard errors of the difference of two independent means)."""
    inputs = FootprintInputs(y0=Uniform(-1.0, 1.0))
    a = landing_footprint(3000, seed=3, chunk_size=1000, inputs=inputs)
    b = landing_footprint(3000, seed=3, chunk_size=700, inputs=inputs)
    assert not np.array_equal(a.x, b.x)
    for k in (0, 1):
        se = math.sqrt((a.summary.cov[k, k] + b.summary.cov[k, k]) / 3000)
        assert abs(a.summary.mean[k] - b.summary.mean[k]) < 5 * se


# --- nothing lost ------------------------------------------------------------------------------------------

@pytest.mark.slow
def test_worker_killed_mid_run_is_retried(own_cluster):
    """SIGKILL a worker while it runs chunks: Dask reruns them elsewhere; the counts still sum to
    n_samples and every number equals the in-process run."""
    _c, client = own_cluster
    pids = client.run(os.getpid)
    killed = {}

    def progress(done, total):
        if killed:
            return
        busy = {addr: keys for addr, keys in client.processing().items() if keys}
        addr = min(busy)
        killed.update(addr=addr, pid=pids[addr], chunks=[int(str(k).rsplit("-", 1)[1]) for k in busy[addr]])
        os.kill(pids[addr], signal.SIGKILL)

    kw = {"seed": 99, "chunk_size": 2500, "inputs": FootprintInputs(theta0=Uniform(0.0, 0.3))}
    remote = landing_footprint(25_000, client=client, progress=progress, **kw)
    assert killed["chunks"], "no chunk was running on the killed worker"
    with pytest.raises(ProcessLookupError):
        os.kill(killed["pid"], 0)
    dead = f"{os.uname().nodename}:{killed['pid']}"
    for i in killed["chunks"]:
        assert remote.chunk_workers[i] != dead  # rerun by another process
    assert sum(remote.counts.values()) == 25_000
    np.testing.assert_array_equal(remote.chunk_sizes, np.full(10, 2500))
    _same(landing_footprint(25_000, **kw), remote)


def test_every_drop_accounted_for_with_failures():
    # Steady-glide descent time from z1 = 0 is 60 / cos(25 deg) = 66.2: with max_time = 30 no drop lands.
    fp = landing_footprint(130, seed=1, chunk_size=50, inputs=FootprintInputs(max_time=30.0))
    assert fp.counts == {"LANDED": 0, "DIVERGED": 0, "SINGULAR": 0, "TIMEOUT": 130}
    assert np.all(np.isnan(fp.x)) and fp.summary.n_failed == 130 and math.isnan(fp.summary.cep50)
    # Pitching starts near the Euler-angle limit with an unstable parachute: a mix of outcomes.
    mix = landing_footprint(600, seed=2, chunk_size=250, inputs=FootprintInputs(theta0=Uniform(-1.3, 1.3),
                                                                                CNalpha=Normal(0.3, 0.2)))
    assert sum(mix.counts.values()) == 600
    assert 0 < mix.counts["LANDED"] < 600
    for name in STATUS_NAMES:
        assert mix.counts[name] == np.count_nonzero(mix.status == Status[name])
    assert np.array_equal(np.isfinite(mix.x), mix.ok)
    assert mix.summary.n_failed == 600 - mix.counts["LANDED"] == mix.n_failed
    assert mix.summary.n_landed == mix.counts["LANDED"]


def test_chunks_and_progress():
    calls = []
    fp = landing_footprint(1050, seed=4, chunk_size=500, progress=lambda d, t: calls.append((d, t)))
    np.testing.assert_array_equal(fp.chunk_sizes, [500, 500, 50])
    assert calls == [(500, 1050), (1000, 1050), (1050, 1050)]
    assert fp.n_chunks == 3 and len(fp.chunk_workers) == 3 and np.all(fp.chunk_wall_s > 0)


# --- statistics --------------------------------------------------------------------------------------------

def test_calm_air_closed_form():
    """theta0 = 0 in calm air is the steady glide: x1f = x0 + (60 - e) tan(alpha0) exactly, y1f = y0.
    The population law is then known: mean (0.3 + (60 - e) tan alpha0, 0), cov diag(0.25, 4/3)."""
    n = 4000
    inputs = FootprintInputs(theta0=Fixed(0.0), x0=Normal(0.3, 0.5), y0=Uniform(-2.0, 2.0), **CALM)
    fp = landing_footprint(n, seed=8, chunk_size=1500, inputs=inputs)
    p = GlideParams()
    glide = (60.0 - p.e) * math.tan(p.alpha0)
    assert fp.counts["LANDED"] == n
    # The drawn offsets, by the documented protocol (theta0 fixed: x0 then y0 from each chunk's stream).
    x0, y0 = [], []
    for child, size in zip(np.random.SeedSequence(8).spawn(3), (1500, 1500, 1000)):
        rng = np.random.default_rng(child)
        x0.append(rng.normal(0.3, 0.5, size))
        y0.append(rng.uniform(-2.0, 2.0, size))
    x0, y0 = np.concatenate(x0), np.concatenate(y0)
    np.testing.assert_allclose(fp.x, x0 + glide, rtol=0, atol=1e-9)
    # dy1/dt = 0 exactly in the planar glide; the Hermite crossing interpolation rounds.
    np.testing.assert_allclose(fp.y, y0, rtol=1e-14, atol=1e-14)
    s = fp.summary
    mean, var = np.array([0.3 + glide, 0.0]), np.array([0.25, 4.0 / 3.0])
    assert np.all(np.abs(s.mean - mean) < 5 * np.sqrt(var / n))
    # Var of a sample variance: (mu4 - sigma^4) / n; normal mu4 = 3 sigma^4, uniform(-a, a) mu4 = a^4 / 5.
    se_var = np.sqrt(np.array([2 * 0.25**2, 16 / 5 - (4 / 3) ** 2]) / n)
    assert np.all(np.abs(np.diag(s.cov) - var) < 5 * se_var)
    assert abs(s.cov[0, 1]) < 5 * math.sqrt(0.25 * 4 / 3 / n)


def test_streaming_matches_the_samples():
    inputs = FootprintInputs(y0=Uniform(-1.0, 1.0), wind_omega=Uniform(0.05, 0.5))
    kw = {"seed": 17, "chunk_size": 700, "inputs": inputs, "bins": (60, 50)}
    full = landing_footprint(2000, **kw)
    stream = landing_footprint(2000, streaming=True, **kw)  # extent from the pilot
    assert stream.x is None and stream.status is None and stream.counts == full.counts
    assert stream.hist.sum() + stream.hist_outside == full.counts["LANDED"]
    np.testing.assert_allclose(stream.summary.mean, full.summary.mean, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(stream.summary.cov, full.summary.cov, rtol=1e-9, atol=1e-13)
    # Every landing moves to its bin centre by at most half the bin diagonal h, so does every order
    # statistic of the distances, so does the CEP.
    h = 0.5 * math.hypot(np.diff(stream.x_edges)[0], np.diff(stream.y_edges)[0])
    assert stream.summary.cep_resolution == pytest.approx(h)
    if stream.hist_outside == 0:
        for q in ("cep50", "cep90"):
            assert abs(getattr(stream.summary, q) - getattr(full.summary, q)) <= h + 1e-12
    # The histogram holds exactly the landings of the sample run in those bins.
    ref, _, _ = np.histogram2d(full.x[full.ok], full.y[full.ok], bins=(stream.x_edges, stream.y_edges))
    np.testing.assert_array_equal(stream.hist, ref)
    for e_s, e_f in zip(stream.summary.ellipses, full.summary.ellipses):
        assert e_s.semi_major == pytest.approx(e_f.semi_major, rel=1e-9)
        assert e_s.semi_minor == pytest.approx(e_f.semi_minor, rel=1e-9)
    # A too-small extent loses nothing: the landings outside are counted, the moments stay exact.
    m = full.summary.mean
    with pytest.warns(RuntimeWarning, match="widen the extent"):  # its CEP90 reaches the edge, and says so
        tight = landing_footprint(2000, streaming=True, extent=((m[0] - 0.05, m[0] + 0.05), (-0.3, 0.3)), **kw)
    inside = (np.abs(full.x - m[0]) <= 0.05) & (np.abs(full.y) <= 0.3)
    assert tight.hist.sum() == np.count_nonzero(inside) and tight.hist_outside == np.count_nonzero(full.ok & ~inside)
    np.testing.assert_allclose(tight.summary.cov, full.summary.cov, rtol=1e-9, atol=1e-13)


# --- bad input -------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs, culprit", [
    ({"n_samples": 0}, "n_samples"), ({"n_samples": -5}, "n_samples"), ({"n_samples": 2.5}, "n_samples"),
    ({"n_samples": True}, "n_samples"), ({"chunk_size": 0}, "chunk_size"), ({"chunk_size": 1.5}, "chunk_size"),
    ({"seed": None}, "seed"), ({"seed": -1}, "seed"), ({"inputs": "calm"}, "inputs"),
    ({"client": "tcp://x"}, "client"), ({"bins": 0}, "bins"), ({"bins": (10, 10, 10)}, "bins"),
    ({"extent": ((1.0, 0.0), (0.0, 1.0))}, "extent"), ({"extent": (0.0, 1.0)}, "extent"),
    ({"extent": ((0.0, np.nan), (0.0, 1.0))}, "extent"), ({"progress": 3}, "progress"),
    ({"streaming": "yes"}, "streaming"),
])
def test_bad_arguments(kwargs, culprit):
    args = {"n_samples": 10, "seed": 0, "chunk_size": 5}
    args.update(kwargs)
    n = args.pop("n_samples")
    with pytest.raises(ValueError, match=culprit):
        landing_footprint(n, **args)


@pytest.mark.parametrize("make, culprit", [
    (lambda: Uniform(1.0, 1.0), "lo < hi"), (lambda: Uniform(0.0, math.inf), "Uniform.hi"),
    (lambda: Normal(0.0, 0.0), "Normal.std"), (lambda: Normal(math.nan, 1.0), "Normal.mean"),
    (lambda: Fixed("1"), "Fixed.value"), (lambda: Fixed(math.inf), "Fixed.value"),
    (lambda: BetaLaw(-1.0, 2.0, 0.0, 1.0), "a must be > -1"),
    (lambda: FootprintInputs(theta0=Normal(0.0, 0.1)), "theta0"),
    (lambda: FootprintInputs(theta0=Uniform(0.0, 2.0)), "theta0"),
    (lambda: FootprintInputs(CNalpha=0.552), "CNalpha"), (lambda: FootprintInputs(wind_omega=None), "wind_omega"),
    (lambda: FootprintInputs(z_ground=0.05), "z_ground"), (lambda: FootprintInputs(dt=0.0), "dt"),
    (lambda: FootprintInputs(max_time=-1.0), "max_time"), (lambda: FootprintInputs(params={}), "params"),
])
def test_bad_distributions(make, culprit):
    with pytest.raises(ValueError, match=culprit):
        make()


# --- CLI -------------------------------------------------------------------------------------------------------

@pytest.mark.slow
def test_cli_writes_npz_csv_png(tmp_path):
    out = tmp_path / "fp"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    r = subprocess.run([sys.executable, "-m", "parachute_glide", "footprint", "--n-samples", "300",
                        "--seed", "2", "--chunk-size", "100", "--theta0-deg", "0", "10", "--omega", "0.4817",
                        "--cnalpha-normal", "0.552", "0.02", "--out", str(out), "--no-progress"],
                       check=False, capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    data = np.load(out.with_suffix(".npz"))
    assert int(data["counts"].sum()) == 300 and data["x"].shape == (300,)
    csv = out.with_suffix(".csv").read_text().splitlines()
    assert csv[0].startswith("key,value") and any(line.startswith("LANDED,") for line in csv)
    assert out.with_suffix(".png").stat().st_size > 10_000
    assert fp_plot_smoke()


def fp_plot_smoke() -> bool:
    fig = plot_footprint(landing_footprint(50, seed=0, chunk_size=50, inputs=FootprintInputs(y0=Uniform(-1, 1))))
    return len(fig.axes[0].patches) == 5  # two CEP circles, three ellipses


def test_a_params_cnalpha_that_would_be_ignored_is_refused():
    with pytest.raises(ValueError, match="params.CNalpha"):
        FootprintInputs(params=GlideParams(CNalpha=0.3))
    assert FootprintInputs(params=GlideParams(CNalpha=0.3), CNalpha=Fixed(0.3)).CNalpha == Fixed(0.3)


def test_cli_refuses_two_laws_for_one_input(capsys):
    from parachute_glide.commands import footprint as cli

    for flags in (["--x0-uniform", "0", "1", "--x0-normal", "0", "1"],
                  ["--cnalpha-uniform", "0.5", "0.6", "--cnalpha-normal", "0.55", "0.01"]):
        with pytest.raises(SystemExit):
            cli.parse(["--n-samples", "10", "--seed", "0", *flags])
        assert "not allowed with argument" in capsys.readouterr().err


# --- steered footprints (stochastic.steered) -----------------------------------------------------------

# Random theta0, drop point, wind amplitude/frequency/phase and C_Nalpha: every kernel array per drop.
STEERED = FootprintInputs(theta0=BetaLaw(2.0, 2.0, 0.0, math.radians(10.0)), x0=Normal(0.0, 1.0),
                          y0=Uniform(-2.0, 2.0), wind_amplitude=Uniform(0.0, 0.3), wind_omega=Uniform(0.05, 0.6),
                          wind_phase=Uniform(0.0, 2 * math.pi), CNalpha=Uniform(0.45, 0.65))


def test_steered_drop_is_the_env_episode_with_the_same_inputs():
    """A steered chunk writes each drop's inputs straight into the kernel arrays; the env reaches the
    same start through its reset options. Same controller, same landing, to the last bit."""
    import gymnasium as gym

    import parachute_env  # noqa: F401
    from parachute_env.guidance import GuidanceController
    from stochastic import steered

    n = 6
    drawn = STEERED.draw(n, np.random.default_rng(3))
    cfg = steered.implied_config(STEERED)[0]
    target = (60.0, 4.0)
    x, y, status = steered.fly_chunk(0, STEERED, drawn, "guidance", target, np.random.SeedSequence(0))
    for i in range(n):
        env = gym.make("ParachuteGlide-v0", config={**{k: v for k, v in cfg.items() if "range" not in k},
                                                   "params": cfg["params"].replace(CNalpha=drawn["CNalpha"][i])})
        wind = AltitudePeriodicWind(*(drawn[f][i] for f in ("wind_mean", "wind_amplitude", "wind_omega", "wind_phase")))
        obs, _ = env.reset(seed=0, options={"theta0": drawn["theta0"][i], "wind": wind, "target": target})
        env.unwrapped._task.X[0, 3] += drawn["x0"][i]  # the drop offset has no reset option
        env.unwrapped._task.X[0, 4] += drawn["y0"][i]
        obs = env.unwrapped._task.observe()[0]
        g = GuidanceController(env.unwrapped.config)
        done = False
        while not done:
            obs, _, term, trunc, info = env.step(g(obs))
            done = term or trunc
        assert info["termination_reason"] == "landed" and status[i] == Status.LANDED
        assert (x[i], y[i]) == tuple(info["landing_point"])


@pytest.mark.slow
def test_steered_footprint_in_process_equals_two_workers_and_streaming(cluster):
    _, client = cluster
    kw = {"seed": 21, "chunk_size": 250, "inputs": STEERED, "controller": "guidance"}
    local = landing_footprint(1000, **kw)
    remote = landing_footprint(1000, client=client, **kw)
    _same(local, remote)
    assert local.miss == remote.miss and local.controller == "guidance"
    # The guidance lands near the drift point from every drop; uncontrolled drops miss it by the glide run.
    free = landing_footprint(1000, seed=21, chunk_size=250, inputs=STEERED)
    run = 60.0 * math.tan(math.radians(25.0))
    assert free.target == local.target and free.miss.cep50 == pytest.approx(run, rel=0.05)
    assert local.miss.cep50 < 0.1 * free.miss.cep50  # (CEP90 about 4 L: these winds are the Gusty preset's)
    # Streaming: the same quantiles within the histogram's resolution, each bound outside the exact one.
    for fp in (landing_footprint(1000, streaming=True, **kw), landing_footprint(1000, streaming=True, client=client, **kw)):
        s, m = fp.miss, local.miss
        assert s.n_landed == m.n_landed and 0 < s.resolution < 0.01
        for name in ("cep50", "cep90", "p99"):
            assert abs(getattr(s, name) - getattr(m, name)) <= s.resolution
            lo, hi = getattr(s, f"{name}_ci")
            assert lo <= getattr(m, f"{name}_ci")[0] + 1e-12 and hi >= getattr(m, f"{name}_ci")[1] - 1e-12
        np.testing.assert_allclose(fp.summary.mean, local.summary.mean, rtol=0, atol=1e-9)


@pytest.mark.slow
def test_steered_worker_killed_mid_run_loses_nothing(own_cluster):
    _c, client = own_cluster
    pids = client.run(os.getpid)
    killed = {}

    def progress(done, total):
        if not killed:
            busy = {addr: keys for addr, keys in client.processing().items() if keys}
            if not busy:  # between chunks on a loaded machine: try at the next progress call
                return
            addr = min(busy)
            killed.update(pid=pids[addr])
            os.kill(pids[addr], signal.SIGKILL)

    kw = {"seed": 8, "chunk_size": 400, "inputs": STEERED, "controller": "guidance"}
    remote = landing_footprint(4000, client=client, progress=progress, **kw)
    assert killed and sum(remote.counts.values()) == 4000
    _same(landing_footprint(4000, **kw), remote)


def test_order_statistic_intervals_cover_the_true_quantile():
    """Misses ~ Rayleigh(1): CEP_q = sqrt(-2 ln(1 - q)). Over 400 ensembles of 300 drops the 95 %
    intervals must cover it at least about 95 % of the time (distribution-free guarantee)."""
    from stochastic.steered import miss_summary

    rng = np.random.default_rng(12)
    hits = {"cep50": 0, "cep90": 0, "p99": 0}
    above = dict.fromkeys(hits, 0)
    truth = {"cep50": math.sqrt(-2 * math.log(0.5)), "cep90": math.sqrt(-2 * math.log(0.1)),
             "p99": math.sqrt(-2 * math.log(0.01))}
    n = 1000  # enough drops that the p99 interval is two-sided (ranks 983-997)
    for _ in range(400):
        x, y = rng.standard_normal(n), rng.standard_normal(n)
        m = miss_summary(x, y, np.ones(n, bool), (0.0, 0.0))
        for k in hits:
            lo, hi = getattr(m, f"{k}_ci")
            assert math.isfinite(lo) and math.isfinite(hi)
            hits[k] += lo <= truth[k] <= hi
            above[k] += truth[k] > hi
    for k, h in hits.items():
        assert h / 400 >= 0.93, (k, h)  # >= 0.95 in law; 0.93 leaves 2 binomial sigmas
        assert above[k] / 400 <= 0.045, (k, above[k])  # each tail holds at most ~2.5 %
    assert hits["p99"] / 400 <= 0.999  # the intervals are not trivially wide
    assert m.cep90_ci[1] - m.cep90_ci[0] < 0.6


def test_steered_failures_are_counted_not_dropped():
    # The guidance rights even C_Nalpha = 0.1 from 69 deg; starts beyond the env's 80 deg attitude
    # limit (1.396 rad) fail at once: (1.5 - 1.396) / 1.5 = 7 % of them, SINGULAR.
    inputs = FootprintInputs(theta0=Uniform(-1.5, 1.5), CNalpha=Uniform(0.1, 0.6))
    fp = landing_footprint(400, seed=3, chunk_size=200, inputs=inputs, controller="guidance")
    assert sum(fp.counts.values()) == 400 and 0 < fp.counts["SINGULAR"] < 60
    assert fp.counts["SINGULAR"] == np.count_nonzero(np.abs(fp.status) == Status.SINGULAR)
    assert fp.miss.n_failed == fp.n_failed == 400 - fp.counts["LANDED"] and fp.miss.n_landed == fp.counts["LANDED"]
    assert np.array_equal(np.isfinite(fp.x), fp.ok)


def _bad_shape(obs):
    return np.zeros((obs.shape[0], 3))


def _nan_late(obs):
    a = np.zeros((obs.shape[0], 2))
    if obs[0, 11] < 30.0:
        a[0, 0] = np.nan
    return a


@pytest.mark.slow
@pytest.mark.parametrize("ctrl,message", [(_bad_shape, "returned shape"), (_nan_late, "returned 1 non-finite")])
def test_bad_controller_output_names_controller_and_chunk(ctrl, message, cluster):
    _, client = cluster
    for c in (None, client):  # raised on the client either way, with no result
        with pytest.raises(ValueError, match=rf"controller '{ctrl.__name__}' {message}.* in chunk \d"):
            landing_footprint(60, seed=1, chunk_size=30, inputs=FootprintInputs(), controller=ctrl, client=c)


def test_policy_folder_for_another_task_is_refused():
    pol = ROOT / "agents" / "policies" / "runs" / "v0Wide-ppo-s100000"
    with pytest.raises(ValueError, match=r"differ in \['params'\]"):
        landing_footprint(10, seed=0, inputs=FootprintInputs(CNalpha=Uniform(0.5, 0.6)), controller=pol)
    with pytest.raises(ValueError, match=r"wind_omega_range"):
        landing_footprint(10, seed=0, inputs=FootprintInputs(wind_omega=Uniform(0.05, 0.6)), controller=pol)
    with pytest.raises(ValueError, match="none of them"):
        landing_footprint(10, seed=0, controller="no-such-folder")
    with pytest.raises(ValueError, match="target must be"):
        landing_footprint(10, seed=0, controller="guidance", target=3.0)
    fp = landing_footprint(20, seed=0, chunk_size=20, controller=pol)  # the paper's inputs: its own task
    assert fp.counts["LANDED"] == 20 and fp.miss.cep90 < 1.0


def test_a_policy_trained_on_its_own_target_draw_fits_the_footprint_of_its_task(tmp_path):
    """The footprint aims at one point: the target draw a policy trained on is not a task
    difference there (whatever its radius, density or move into reach); its wind still is."""
    import json

    from agents.steering import policy_mismatch

    (tmp_path / "train_args.json").write_text(json.dumps({
        "env_id": "ParachuteGlide-v0",
        "env_config": {"target_radius": 0.9, "target_density": "radius", "target_reachable": True}}))
    assert policy_mismatch(tmp_path, FootprintInputs()) == []
    assert "wind_omega_range" in policy_mismatch(tmp_path, FootprintInputs(wind_omega=Uniform(0.05, 0.6)))


def test_cli_steered_compare_prints_intervals_and_writes_the_figure(tmp_path, capsys):
    from parachute_glide.commands import footprint as cli

    out = tmp_path / "st"
    fp = cli.run(["--n-samples", "400", "--seed", "3", "--chunk-size", "200", "--controller", "guidance", "--compare",
                   "--amplitude-uniform", "0", "0.3", "--omega-uniform", "0.05", "0.6", "--out", str(out),
                   "--no-progress"])
    text = capsys.readouterr().out
    lo, hi = fp.miss.cep90_ci
    assert f"CEP90: {fp.miss.cep90:.4f} L  [{lo:.4f}, {hi:.4f}]" in text and lo <= fp.miss.cep90 <= hi
    rows = dict(line.split(",", 1) for line in Path(f"{out}.csv").read_text().splitlines()[1:])
    assert rows["controller"] == "guidance" and float(rows["miss_cep90"]) == fp.miss.cep90
    assert Path(f"{out}.compare.png").stat().st_size > 20_000
    for flags, message in ((["--compare"], "--compare needs --controller"),
                           (["--controller", "nowhere"], "none of them")):
        with pytest.raises(SystemExit):
            cli.parse(["--n-samples", "10", "--seed", "0", "--out", str(tmp_path / "x"), *flags])
        assert message in capsys.readouterr().err


@pytest.mark.slow
def test_planner_footprint_lands_on_the_target_with_per_drop_cnalpha():
    """The planner's rollouts copy each drop's own C_Nalpha (GlideTask.copy_rows): its plan is the
    flight, so it lands on the target (with the task's default C_Nalpha in its rollouts it would not)."""
    fp = landing_footprint(4, seed=1, chunk_size=4, controller="planner",
                           inputs=FootprintInputs(CNalpha=Uniform(0.4, 0.6)))
    assert fp.counts["LANDED"] == 4 and fp.miss.p99 < 1e-3


def test_gusty_policy_flies_the_gusty_laws_it_was_trained_on():
    """The Gusty preset's laws as footprint inputs are its task (no mismatch), and its shipped policy,
    which identifies each drop's wind as it flies (stateful), steers them."""
    from agents.training import SHIPPED_POLICIES

    gusty = FootprintInputs(wind_amplitude=Uniform(0.0, 0.3), wind_omega=Uniform(0.05, 0.6),
                            wind_phase=Uniform(0.0, 2 * math.pi))
    pol = SHIPPED_POLICIES["ParachuteGlideGusty-v0"]
    fp = landing_footprint(64, seed=4, chunk_size=64, inputs=gusty, controller=pol)
    guided = landing_footprint(64, seed=4, chunk_size=64, inputs=gusty, controller="guidance")
    assert fp.counts["LANDED"] == 64 and fp.miss.cep50 < guided.miss.cep50
    with pytest.raises(ValueError, match=r"differ in \['wind_omega_range'\]"):
        landing_footprint(8, seed=0, controller=pol, inputs=FootprintInputs(
            wind_amplitude=Uniform(0.0, 0.3), wind_omega=Uniform(0.05, 0.5), wind_phase=Uniform(0.0, 2 * math.pi)))


def test_named_controllers_need_agents_and_say_so(monkeypatch):
    """stochastic builds only "guidance": "planner", "predictor" and policy folders are registered
    by ``import agents``; without them the footprint names the fix."""
    import stochastic.steered as S

    monkeypatch.setattr(S, "_REGISTRY", {"guidance": S.GuidanceFactory()})
    monkeypatch.setattr(S, "_POLICY_LOADER", [])
    for name in ("planner", "predictor"):
        with pytest.raises(ValueError, match=rf"controller '{name}' is implemented in the agents package: import agents"):
            landing_footprint(4, seed=0, controller=name)
    with pytest.raises(ValueError, match="is a policy folder: import agents first"):
        landing_footprint(4, seed=0, controller=ROOT / "agents" / "policies" / "ppo-largetilt")
    with pytest.raises(ValueError, match="none of them"):
        landing_footprint(4, seed=0, controller="no-such-folder")
    assert S.controller_names() == ("guidance",)


def test_stochastic_imports_nothing_of_agents():
    code = "import sys, stochastic, stochastic.steered, stochastic.footprint; print(sorted(m for m in sys.modules if m.split('.')[0] == 'agents'))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"


def test_footprint_controller_factories_are_picklable_and_fly_as_their_names():
    """agents.steering.footprint_controller returns the factory a name stands for; pickled and
    back (what a Dask or process worker gets) it flies the same drops bit for bit."""
    import pickle

    from agents.steering import PlannerFactory, PolicyFactory, PredictorFactory, footprint_controller
    from stochastic.steered import ControllerFactory, controller_names

    assert set(controller_names()) >= {"guidance", "planner", "predictor"}
    assert isinstance(footprint_controller("planner"), PlannerFactory)
    assert isinstance(footprint_controller("predictor"), PredictorFactory)
    pol = footprint_controller(ROOT / "agents" / "policies" / "ppo-largetilt")
    assert isinstance(pol, PolicyFactory) and isinstance(pol, ControllerFactory) and pol.name.startswith("policy ")
    assert pickle.loads(pickle.dumps(pol)) == pol
    inputs = FootprintInputs(CNalpha=Uniform(0.4, 0.6))
    named = landing_footprint(4, seed=2, chunk_size=2, inputs=inputs, controller="planner")
    factory = pickle.loads(pickle.dumps(footprint_controller("planner")))
    again = landing_footprint(4, seed=2, chunk_size=2, inputs=inputs, controller=factory)
    _same(named, again)
    assert named.controller == again.controller == "planner"
    with pytest.raises(ValueError, match="none of them"):
        footprint_controller("no-such-folder")
    with pytest.raises(ValueError, match="lean planner was a research device"):
        landing_footprint(4, seed=0, controller="lean:somewhere")


def test_a_policy_folder_asking_for_a_removed_device_is_refused(tmp_path):
    import json
    import shutil

    src = ROOT / "agents" / "policies" / "ppo-largetilt"
    for key, value in (("base", "base"), ("base_smoothing", 0.5), ("wind_moments", 3)):
        folder = tmp_path / key
        shutil.copytree(src, folder)
        spec = json.loads((folder / "residual.json").read_text())
        (folder / "residual.json").write_text(json.dumps({**spec, key: value}))
        with pytest.raises(ValueError, match="research device removed in this release"):
            landing_footprint(4, seed=0, controller=folder, allow_config_mismatch=True)


@pytest.mark.slow
def test_planner_footprint_on_dask_matches_in_process(cluster):
    """The registered factories are pickled to the workers: the same drops, bit for bit."""
    _, client = cluster
    inputs = FootprintInputs(CNalpha=Uniform(0.4, 0.6))
    local = landing_footprint(4, seed=7, chunk_size=2, inputs=inputs, controller="planner")
    remote = landing_footprint(4, seed=7, chunk_size=2, inputs=inputs, controller="planner", client=client)
    _same(local, remote)


def test_predictor_footprint_lands_the_gusty_drops_near_the_drift_point():
    """``"predictor"`` flies the predictor-corrector guidance: on the Gusty laws it lands the drops
    far closer to the drift point than the guidance it corrects."""
    gusty = FootprintInputs(wind_amplitude=Uniform(0.0, 0.3), wind_omega=Uniform(0.05, 0.6),
                            wind_phase=Uniform(0.0, 2 * math.pi))
    npc = landing_footprint(16, seed=6, chunk_size=16, inputs=gusty, controller="predictor")
    guided = landing_footprint(16, seed=6, chunk_size=16, inputs=gusty, controller="guidance")
    assert npc.counts["LANDED"] == 16 and npc.controller == "predictor"
    assert npc.miss.cep50 < 0.2 * guided.miss.cep50


def test_streaming_with_a_given_extent_runs_no_pilot(monkeypatch):
    import stochastic.footprint.ensemble as F

    monkeypatch.setattr(F, "_pilot_extent", lambda *a, **k: pytest.fail("pilot run although extent was given"))
    fp = landing_footprint(200, seed=1, chunk_size=100, streaming=True, extent=((50.0, 110.0), (-5.0, 5.0)),
                           controller="guidance")
    full = landing_footprint(200, seed=1, chunk_size=100, controller="guidance")
    assert fp.miss.n_landed == 200 and abs(fp.miss.cep90 - full.miss.cep90) <= fp.miss.resolution


# --- per-drop parameter draws and turbulence --------------------------------------------------------------------

DRAWN_FIELDS = {"CNalpha": 0.5, "CT0": 0.75, "CTalpha": -0.12, "alpha0": 0.4, "i": 1.1, "k": 0.9, "R1": 0.12,
                "R2": 0.08}


def test_fixed_parameter_ranges_equal_the_fixed_parameters():
    """low == high draws exactly that value: the footprint is the fixed-parameter one bit for bit
    (every field, the drop's trim alpha0 and payload offset e included), and the other inputs'
    draws are those of the inputs without ranges."""
    base = {"theta0": Uniform(-0.2, 0.2), "y0": Uniform(-1.0, 1.0), "wind_omega": Uniform(0.05, 0.5)}
    ranged = FootprintInputs(params_ranges={f: (v, v) for f, v in DRAWN_FIELDS.items()}, **base)
    fixed = FootprintInputs(params=GlideParams(**DRAWN_FIELDS), CNalpha=Fixed(DRAWN_FIELDS["CNalpha"]), **base)
    a = landing_footprint(600, seed=4, chunk_size=250, inputs=ranged)
    b = landing_footprint(600, seed=4, chunk_size=250, inputs=fixed)
    _same(a, b)
    assert a.counts["LANDED"] == 600 and ranged.resolved_max_time == fixed.resolved_max_time
    # Ranges of no field, and no ranges at all, leave the footprint as it was.
    _same(landing_footprint(300, seed=4, chunk_size=250, inputs=FootprintInputs(params_ranges={}, **base)),
          landing_footprint(300, seed=4, chunk_size=250, inputs=FootprintInputs(**base)))


def test_parameter_draws_follow_the_documented_stream_and_the_calm_glide():
    """alpha0 and R1 drawn per drop, theta0 = 0 in calm air: every drop is its own steady glide,
    x1f = x0 + (60 - e) tan(alpha0) with its own alpha0 and e = R1 / (1 + R1), the draws being
    those of the chunk's parameter stream (SeedSequence child PARAMS_STREAM_KEY, fields in order)."""
    from stochastic.footprint import PARAMS_STREAM_KEY

    ranges = {"R1": (0.05, 0.2), "alpha0": (0.35, 0.5), "CT0": (0.6, 0.8)}
    inputs = FootprintInputs(theta0=Fixed(0.0), x0=Normal(0.0, 0.5), params_ranges=ranges, **CALM)
    fp = landing_footprint(500, seed=9, chunk_size=200, inputs=inputs)
    assert fp.counts["LANDED"] == 500
    x, alpha0, e = [], [], []
    for child, size in zip(np.random.SeedSequence(9).spawn(3), (200, 200, 100)):
        x.append(np.random.default_rng(child).normal(0.0, 0.5, size))
        own = np.random.SeedSequence(child.entropy, spawn_key=tuple(child.spawn_key) + (PARAMS_STREAM_KEY,))
        rng = np.random.default_rng(own)
        r1 = rng.uniform(*ranges["R1"], size)  # FIELDS order: R1, R2, k, i, alpha0, CT0, ...
        alpha0.append(rng.uniform(*ranges["alpha0"], size))
        e.append(r1 / (1.0 + r1))
    x, alpha0, e = map(np.concatenate, (x, alpha0, e))
    np.testing.assert_allclose(fp.x, x + (60.0 - e) * np.tan(alpha0), rtol=0, atol=1e-9)
    # The laws: alpha0 and e vary, so the landings spread far beyond the x0 offsets alone.
    assert fp.summary.std[0] > 4 * 0.5
    # The slowest descent sets max_time: alpha0's upper end.
    assert inputs.resolved_max_time == default_max_time(0.0, 60.0, GlideParams(alpha0=0.5))


def test_a_cnalpha_range_spreads_the_footprint_like_a_cnalpha_law():
    """params_ranges['CNalpha'] = (lo, hi) and CNalpha=Uniform(lo, hi) draw the same law from
    different streams: their footprints agree in distribution (means within 5 standard errors)."""
    a = landing_footprint(2000, seed=2, chunk_size=1000,
                          inputs=FootprintInputs(params_ranges={"CNalpha": (0.4, 0.7)}))
    b = landing_footprint(2000, seed=3, chunk_size=1000, inputs=FootprintInputs(CNalpha=Uniform(0.4, 0.7)))
    fixed = landing_footprint(2000, seed=2, chunk_size=1000)
    se = math.sqrt((a.summary.cov[0, 0] + b.summary.cov[0, 0]) / 2000)
    assert abs(a.summary.mean[0] - b.summary.mean[0]) < 5 * se
    assert min(a.summary.cov[0, 0], b.summary.cov[0, 0]) > 2 * fixed.summary.cov[0, 0]


@pytest.mark.parametrize("make, culprit", [
    (lambda: FootprintInputs(params_ranges={"CD": (0.1, 0.2)}), "unknown field 'CD'"),
    (lambda: FootprintInputs(params_ranges={"CT0": (0.8, 0.7)}), r"params_ranges\['CT0'\] must have low <= high"),
    (lambda: FootprintInputs(params_ranges={"CT0": 0.7}), r"params_ranges\['CT0'\] must be a pair"),
    (lambda: FootprintInputs(params_ranges={"CT0": (0.7, math.inf)}), r"params_ranges\['CT0'\] must be finite"),
    (lambda: FootprintInputs(params_ranges={"alpha0": (0.2, 1.6)}), r"params_ranges\['alpha0'\].*validity.*alpha0"),
    (lambda: FootprintInputs(params_ranges={"k": (0.0, 1.0)}), r"params_ranges\['k'\].*k must be > 0"),
    (lambda: FootprintInputs(params_ranges={"i": (-1.0, 1.0)}), r"params_ranges\['i'\].*i must be > 0"),
    (lambda: FootprintInputs(params_ranges={"R1": (0.1, 100.0)}, z_ground=0.5), r"params_ranges\['R1'\].*z_ground"),
    (lambda: FootprintInputs(params_ranges=[("CT0", 0.6, 0.8)]), "params_ranges must be None or a dict"),
    (lambda: FootprintInputs(params_ranges={"CNalpha": (0.4, 0.6)}, CNalpha=Uniform(0.4, 0.6)), "C_Nalpha has a law twice"),
    (lambda: FootprintInputs(turbulence={"sigma": (0.1, -0.1, 0.1), "length": (10.0, 10.0, 10.0)}),
     r"turbulence.*sigma\[1\] \(v\) must be >= 0"),
    (lambda: FootprintInputs(turbulence={"sigma": (0.1, 0.1, 0.1), "length": (10.0, 0.0, 10.0)}),
     r"turbulence.*length\[1\] \(v\) must be > 0"),
    (lambda: FootprintInputs(turbulence={"sigma": (0.1, math.nan, 0.1), "length": (10.0, 10.0, 10.0)}),
     r"turbulence.*sigma\[1\] \(v\) must be finite"),
    (lambda: FootprintInputs(turbulence={"sigma": (0.1, 0.1, 0.1)}), "turbulence must have the keys"),
    (lambda: FootprintInputs(turbulence={"height": 30.0, "w20": "gale"}), "w20 must be a number"),
    (lambda: FootprintInputs(turbulence={"height": 30.0, "w20": -1.0}), "w20 must be >= 0"),
    (lambda: FootprintInputs(turbulence={"height": 500.0, "w20": 1.0}), "height must lie in"),
    (lambda: FootprintInputs(turbulence="light"), "turbulence must be None, a Dryden or a dict"),
    (lambda: FootprintInputs(gust_spacing=0.0), "gust_spacing must be > 0"),
])
def test_bad_parameter_ranges_and_turbulence(make, culprit):
    with pytest.raises(ValueError, match=culprit):
        make()


def test_parameter_draws_and_turbulence_are_for_uncontrolled_footprints():
    with pytest.raises(ValueError, match="params_ranges.*uncontrolled footprints"):
        landing_footprint(10, seed=0, inputs=FootprintInputs(params_ranges={"CT0": (0.6, 0.8)}),
                          controller="guidance")


def test_cli_parameter_ranges_and_turbulence_flags(capsys):
    from parachute_glide.commands import footprint as cli

    base = ["--n-samples", "10", "--seed", "1", "--out", "/nonexistent-dir/fp"]
    for extra, culprit in ((["--param-range", "CD", "0", "1"], "--param-range has an unknown field 'CD'"),
                           (["--param-range", "CT0", "0.8", "0.7"], r"--param-range\['CT0'\] must have low <= high"),
                           (["--param-range", "CT0", "a", "0.7"], "--param-range CT0 LO HI needs two numbers"),
                           (["--param-range", "CT0", "0.6", "0.7", "--param-range", "CT0", "0.6", "0.8"], "given twice"),
                           (["--turbulence-sigma", "-1", "0", "0", "--turbulence-length", "1", "1", "1"],
                            r"--turbulence-sigma/--turbulence-length: Dryden: sigma\[0\] \(u\) must be >= 0"),
                           (["--turbulence-sigma", "1", "0", "0"], "go together"),
                           (["--turbulence-low-altitude", "30", "gale"], "--turbulence-low-altitude: w20"),
                           (["--param-range", "CT0", "0.6", "0.8", "--controller", "guidance"], "uncontrolled drops")):
        with pytest.raises(SystemExit):
            cli.parse(base + extra)
        assert re.search(culprit, capsys.readouterr().err), extra
    a = cli.build_parser().parse_args(["--n-samples", "10", "--seed", "1", "--param-range", "CT0", "0.6", "0.8",
                                       "--turbulence-low-altitude", "30", "moderate"])
    assert cli.param_ranges(a) == {"CT0": (0.6, 0.8)}
    assert cli.turbulence_spec(a) == {"height": 30.0, "w20": "moderate"}


LIGHT = {"sigma": (0.1, 0.1, 0.08), "length": (57.0, 57.0, 30.0)}


def test_zero_intensity_turbulence_is_the_footprint_without_turbulence():
    """sigma = 0: every drop flies an all-zero gust table, and lands where it lands without one, bit
    for bit (with random theta0, wind and C_Nalpha; and with parameter draws)."""
    zero = {"sigma": (0.0, 0.0, 0.0), "length": (57.0, 57.0, 30.0)}
    base = {"theta0": Uniform(-0.2, 0.2), "wind_omega": Uniform(0.05, 0.5), "CNalpha": Uniform(0.45, 0.65)}
    for extra in ({}, {"params_ranges": {"CT0": (0.6, 0.8), "alpha0": (0.4, 0.45)}}):
        a = landing_footprint(300, seed=6, chunk_size=120, inputs=FootprintInputs(turbulence=zero, **base, **extra))
        b = landing_footprint(300, seed=6, chunk_size=120, inputs=FootprintInputs(**base, **extra))
        _same(a, b)
        assert a.counts["LANDED"] == 300


def test_each_drop_flies_the_gusts_of_its_own_seed(monkeypatch):
    """Drop j of chunk i flies ``gust_table(max_time, [s_j])`` with s_j the j-th SeedSequence child of
    the chunk seed's child GUST_STREAM_KEY: one descent checked alone against the footprint. The
    blocks the tables are built in do not matter (a block of 7 drops gives the same landings)."""
    from parachute_env.dynamics import Y1
    from parachute_env.turbulence import Dryden
    from stochastic.footprint import GUST_STREAM_KEY
    from stochastic.footprint import inputs as inputs_module

    inputs = FootprintInputs(turbulence=LIGHT, params_ranges={"CT0": (0.6, 0.8)})
    fp = landing_footprint(150, seed=12, chunk_size=60, inputs=inputs)
    assert fp.counts["LANDED"] == 150
    children = np.random.SeedSequence(12).spawn(3)
    for i, j in ((0, 0), (1, 41), (2, 29)):
        child = children[i]
        size = (60, 60, 30)[i]
        rng = np.random.default_rng(child)
        theta0 = math.radians(10.0) * rng.beta(3.0, 3.0, size)
        own = np.random.SeedSequence(child.entropy, spawn_key=tuple(child.spawn_key) + (2**32 + 1,))
        ct0 = np.random.default_rng(own).uniform(0.6, 0.8, size)
        gust_parent = np.random.SeedSequence(child.entropy, spawn_key=tuple(child.spawn_key) + (GUST_STREAM_KEY,))
        seed_j = gust_parent.spawn(size)[j]
        p = GlideParams(CT0=ct0[j])
        table = Dryden(**LIGHT).gust_table(inputs.resolved_max_time, [seed_j], spacing=0.5)
        d = descend(initial_state(theta0[j:j + 1], p), p, AltitudePeriodicWind(1.0, 0.1, 0.1, 0.0),
                    max_time=inputs.resolved_max_time, gusts=table)
        assert d.status[0] == Status.LANDED
        assert (fp.x[60 * i + j], fp.y[60 * i + j]) == (d.x_land[0, X1], d.x_land[0, Y1])
    monkeypatch.setattr(inputs_module, "GUST_BLOCK", 7)
    assert inputs.gust_block == 7
    _same(fp, landing_footprint(150, seed=12, chunk_size=60, inputs=inputs))


def test_a_weak_longitudinal_gust_drifts_the_landing_as_the_air_does():
    """A weak u-only gust (sigma_u = 0.02, theta0 = 0) carries the parachute as a tracer of the air:
    x1f - E x1f = integral of u over the descent time T = (60 - e) / cos(alpha0), whose variance for
    the exponential autocorrelation is 2 sigma^2 L^2 (T / L - 1 + exp(-T / L)). Monte Carlo of 1000
    drops: the standard deviation within 12 % (5 standard errors, 1 / sqrt(2 n) relative)."""
    p = GlideParams()
    T = (60.0 - p.e) / math.cos(p.alpha0)
    for L in (20.0, 200.0):
        inputs = FootprintInputs(theta0=Fixed(0.0), turbulence={"sigma": (0.02, 0.0, 0.0), "length": (L, L, L)})
        fp = landing_footprint(1000, seed=3, inputs=inputs)
        closed = 0.02 * L * math.sqrt(2.0 * (T / L - 1.0 + math.exp(-T / L)))
        assert abs(fp.summary.std[0] / closed - 1.0) < 0.12, (L, fp.summary.std[0], closed)
        np.testing.assert_array_equal(fp.y, np.zeros(1000))  # u along the wind: the drop stays planar


def test_the_footprint_spreads_monotonically_with_the_turbulence_intensity():
    """turbulence_spread: the random theta0 alone spreads the paper's drop along x1f only; the
    handbook's light, moderate and severe low-altitude turbulence spread it far more, each more than
    the last (the cases share their random numbers; margins a third of the measured ratios' excess)."""
    from stochastic.footprint import plot_turbulence_spread, turbulence_spread

    res = turbulence_spread(150, seed=1)
    cep = {r.intensity: r.cep90 for r in res.rows if r.theta0_random}
    std = {r.intensity: r.std for r in res.rows if r.theta0_random}
    assert std["none"][1] == 0.0 and std["light"][1] > 1.0
    assert cep["light"] > 20 * cep["none"]
    assert cep["moderate"] > 1.3 * cep["light"] and cep["severe"] > 1.08 * cep["moderate"]
    assert std["moderate"][0] > 1.3 * std["light"][0] and std["severe"][0] > 1.08 * std["moderate"][0]
    alone = {r.intensity: r.cep90 for r in res.rows if not r.theta0_random}
    assert set(alone) == {"light", "moderate", "severe"}
    assert all(0.7 < alone[k] / cep[k] < 1.3 for k in alone)  # the turbulence, not theta0, sets the spread
    assert all(sum(r.counts.values()) == 150 for r in res.rows)
    assert len(plot_turbulence_spread(res).axes) >= 2
    with pytest.raises(ValueError, match="intensities"):
        turbulence_spread(10, seed=0, intensities=("gale",))
    with pytest.raises(ValueError, match="height must lie in"):
        turbulence_spread(10, seed=0, height=500.0)


@pytest.mark.slow
def test_turbulent_footprint_with_parameter_draws_on_two_workers_equals_in_process(cluster):
    _, client = cluster
    inputs = FootprintInputs(theta0=Uniform(-0.2, 0.2), wind_omega=Uniform(0.05, 0.5), turbulence=LIGHT,
                             params_ranges={"CNalpha": (0.45, 0.65), "CT0": (0.6, 0.8), "alpha0": (0.4, 0.45),
                                            "k": (0.9, 1.1)})
    kw = {"seed": 17, "chunk_size": 130, "inputs": inputs}
    local = landing_footprint(500, **kw)
    remote = landing_footprint(500, client=client, **kw)
    _same(local, remote)
    assert len(set(remote.chunk_workers)) == 2 and local.counts["LANDED"] == 500
    ls = landing_footprint(500, streaming=True, bins=40, **kw)
    rs = landing_footprint(500, client=client, streaming=True, bins=40, **kw)
    np.testing.assert_array_equal(ls.hist, rs.hist)
    np.testing.assert_array_equal(ls.summary.cov, rs.summary.cov)


def test_cli_flies_parameter_draws_and_turbulence(tmp_path, capsys):
    """The flags reach the footprint: the same landings as the API with the same inputs."""
    from parachute_glide.commands import footprint as cli

    out = tmp_path / "turb"
    fp = cli.run(["--n-samples", "60", "--seed", "3", "--chunk-size", "25", "--param-range", "CT0", "0.65", "0.75",
                  "--turbulence-low-altitude", "30", "light", "--out", str(out), "--no-progress"])
    api = landing_footprint(60, seed=3, chunk_size=25, inputs=FootprintInputs(
        params_ranges={"CT0": (0.65, 0.75)}, turbulence={"height": 30.0, "w20": "light"}))
    _same(fp, api)
    assert fp.summary.std[1] > 0.5  # the turbulence spreads the planar drop sideways
    csv = out.with_suffix(".csv").read_text()
    assert "params_ranges" in csv and "Dryden(sigma=" in csv
    capsys.readouterr()
