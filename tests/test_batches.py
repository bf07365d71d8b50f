"""Per-trajectory parameters and winds as arrays (ParamsBatch, WindBatch): the same results as the
sequences of objects they replace, bit for bit, on both backends, in the env's task and in the
footprint; and the checks that name the culprit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from parachute_env import GlideParams
from parachute_env.dynamics import evaluate_wind, initial_state
from parachute_env.envs.task import GlideTask, make_config
from parachute_env.params import FIELDS, ParamsBatch
from parachute_env.simulate import advance, cross_levels, default_max_time, descend, integrate
from parachute_env.wind import MAX_PHASE, AltitudePeriodicWind, ShearWind, TimePeriodicWind, WindBatch
from stochastic.footprint import Fixed, FootprintInputs, Normal, Uniform

RESULT_FIELDS = ("t_land", "x_land", "status", "max_abs_theta")


def _same_descent(a, b) -> None:
    for f in RESULT_FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def _mixed_winds(rng, n):
    """n winds of every kind: calm, altitude- and time-periodic, shear with two exponents (0.5,
    whose scalar power numpy takes as a sqrt, and 0.7)."""
    out = []
    for code in rng.integers(0, 5, n):
        out.append([None,
                    AltitudePeriodicWind(1.0, rng.uniform(0, 0.3), rng.uniform(0.05, 2.0), rng.uniform(0, 6)),
                    TimePeriodicWind(rng.uniform(0.5, 1.5), rng.uniform(0, 0.3), rng.uniform(0.05, 2.0)),
                    ShearWind(exponent=0.5, scale=rng.uniform(0.1, 0.3)),
                    ShearWind(exponent=0.7, x_gradient=rng.uniform(0.0, 0.05))][code])
    return out


# --- ParamsBatch ---------------------------------------------------------------------------------------

def test_params_batch_broadcasts_and_round_trips():
    p = GlideParams(R1=0.2, CT0=0.75)
    cna = np.array([0.4, 0.5, 0.6])
    batch = ParamsBatch.from_params(p, CNalpha=cna)
    assert len(batch) == 3
    assert list(batch) == [p.replace(CNalpha=c) for c in cna]
    np.testing.assert_array_equal(batch.as_array(), np.array([p.replace(CNalpha=c).as_array() for c in cna]))
    seq = [GlideParams(CNalpha=c, k=k) for c, k in ((0.5, 1.0), (0.6, 2.0))]
    assert list(ParamsBatch.from_sequence(seq)) == seq
    # All numbers: a batch of one, for any number of trajectories.
    one = ParamsBatch(CNalpha=0.3)
    assert len(one) == 1 and one[0] == GlideParams(CNalpha=0.3)
    np.testing.assert_array_equal(one.as_array(4), np.tile(GlideParams(CNalpha=0.3).as_array(), (4, 1)))
    with pytest.raises(ValueError, match=r"one value per trajectory \(4\) or one for all, got 3"):
        batch.as_array(4)


def test_params_batch_copies_and_is_read_only():
    cna = np.array([0.4, 0.5])
    batch = ParamsBatch(CNalpha=cna)
    cna[0] = 9.0
    assert batch.CNalpha[0] == 0.4 and cna.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        batch.CNalpha[0] = 1.0
    with pytest.raises(AttributeError):
        batch.CNalpha = np.array([1.0, 2.0])


@pytest.mark.parametrize("kwargs,message", [
    ({"CNalpha": [0.5, float("nan")]}, r"CNalpha\[1\] must be finite, got nan"),
    ({"CNalpha": float("nan")}, r"^CNalpha must be finite, got nan$"),  # a number: GlideParams' message
    ({"k": [1.0, 1.0, 0.0]}, r"k\[2\] must be > 0, got 0.0"),
    ({"R2": [-0.1]}, r"R2\[0\] must be >= 0, got -0.1"),
    ({"alpha0": [0.3, math.pi / 2]}, r"alpha0\[1\] must lie in \(0, pi/2\) radians"),
    ({"alpha0": 0.0}, r"^alpha0 must lie in \(0, pi/2\) radians, got 0.0$"),
    ({"CNalpha": [0.5, 0.6], "k": [1.0, 2.0, 3.0]}, "one length .* got k 3, CNalpha 2"),
    ({"CNalpha": [True, False]}, "CNalpha must be real numbers, got dtype bool"),
    ({"CNalpha": [0.5 + 1j]}, "CNalpha must be real numbers, got dtype complex128"),
    ({"CNalpha": [[0.5]]}, r"CNalpha must be a number or a non-empty 1-D array, got shape \(1, 1\)"),
    ({"CNalpha": []}, r"CNalpha must be a number or a non-empty 1-D array, got shape \(0,\)"),
    ({"CT0": "0.7"}, "CT0 must be a real number"),
])
def test_params_batch_names_the_culprit(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ParamsBatch(**kwargs)


def test_params_batch_refuses_unknown_fields_and_bad_sequences():
    with pytest.raises(ValueError, match=r"no fields \['Cna'\]"):
        ParamsBatch.from_params(GlideParams(), Cna=[0.5])
    with pytest.raises(ValueError, match=r"params\[1\] must be a GlideParams, got dict"):
        ParamsBatch.from_sequence([GlideParams(), {"CNalpha": 0.5}])
    with pytest.raises(ValueError, match="at least one GlideParams"):
        ParamsBatch.from_sequence([])


# --- WindBatch -----------------------------------------------------------------------------------------

def test_wind_batch_round_trips_the_kernel_specs():
    winds = _mixed_winds(np.random.default_rng(0), 40)
    batch = WindBatch.from_winds(winds)
    assert list(batch) == winds
    # The constructors are the classes' fields as arrays, numbers broadcast.
    a = np.array([0.1, 0.2, 0.3])
    assert list(WindBatch.altitude_periodic(amplitude=a, phase=0.5)) == [
        AltitudePeriodicWind(amplitude=v, phase=0.5) for v in a]
    assert list(WindBatch.time_periodic(mean=0.0, omega=a)) == [TimePeriodicWind(mean=0.0, omega=v) for v in a]
    assert list(WindBatch.shear(exponent=a)) == [ShearWind(exponent=v) for v in a]
    assert len(WindBatch.altitude_periodic()) == 1 and WindBatch(0, np.zeros(4))[0] is None


@pytest.mark.parametrize("make,message", [
    (lambda: WindBatch.altitude_periodic(omega=[0.1, float("nan")]), r"WindBatch: omega\[1\] must be finite, got nan"),
    (lambda: WindBatch.time_periodic(phase=[0.0, 2 * MAX_PHASE]), r"WindBatch: phase\[1\] must be <= MAX_PHASE"),
    (lambda: WindBatch.shear(exponent=[0.7, 0.0]), r"WindBatch: exponent\[1\] must be > 0"),
    (lambda: WindBatch([1, 3], [[1.0, 0.1, 0.1, 0.0], [0.23, 0.03, -1.0, 60.0]]), r"exponent\[1\] must be > 0"),
    (lambda: WindBatch([0, 7], np.zeros(4)), r"WindBatch: codes\[1\] must be CALM \(0\)"),
    (lambda: WindBatch([1.0], np.zeros(4)), "codes must be an integer"),
    (lambda: WindBatch(1, np.zeros(3)), r"params must be real numbers of shape \(4,\)"),
    (lambda: WindBatch([1, 1, 1], np.zeros((2, 4))), r"codes \(3\) and params \(2\) must have one length"),
    (lambda: WindBatch.altitude_periodic(mean=[1.0, 2.0], omega=[0.1, 0.2, 0.3]), "got mean 2, amplitude 1, omega 3"),
    (lambda: WindBatch.altitude_periodic(amplitude="0.1"), "amplitude must be a real number"),
    (lambda: WindBatch.from_winds([None, lambda x1, z1, t: (0, 0, 0, 0)]), r"winds\[1\] must be None or a built-in"),
])
def test_wind_batch_names_the_culprit(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_wind_batch_values_are_each_winds_own():
    """The numpy path's wind of a batch: each row as its own object gives it (evaluate_wind), to
    the last bit, zeros at non-finite positions."""
    rng = np.random.default_rng(1)
    n = 300
    winds = _mixed_winds(rng, n)
    batch = WindBatch.from_winds(winds)
    x1, z1, t = rng.uniform(-5, 80, n), rng.uniform(-1, 70, n), rng.uniform(0, 300, n)
    x1[7] = np.nan
    got = batch.values(x1, z1, t)
    for i in range(n):
        want = evaluate_wind(winds[i], x1[i:i + 1], z1[i:i + 1], t[i:i + 1])
        for g, w in zip(got, want):
            assert g[i] == w[0], (i, winds[i])
    rows = np.array([5, 3, 3])
    sub = batch.values(x1[rows], z1[rows], t[rows], rows)
    for g, full in zip(sub, got):
        np.testing.assert_array_equal(g, full[rows])


# --- the integrators -----------------------------------------------------------------------------------

@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_descend_batches_equal_the_object_sequences(backend):
    rng = np.random.default_rng(2)
    n = 80 if backend == "numba" else 24  # above and below SERIAL_BELOW on numba
    x0 = initial_state(rng.uniform(0.0, 0.3, n))
    cna = rng.normal(0.552, 0.05, n)
    k = rng.uniform(0.8, 1.2, n)
    winds = _mixed_winds(rng, n)
    objects = descend(x0, [GlideParams(CNalpha=c, k=kk) for c, kk in zip(cna, k)], winds, max_time=300.0,
                      backend=backend)
    arrays = descend(x0, ParamsBatch(CNalpha=cna, k=k), WindBatch.from_winds(winds), max_time=300.0,
                     backend=backend)
    _same_descent(objects, arrays)
    assert objects.counts()["LANDED"] > n // 2  # the comparison covers landings
    # Batches of one serve every trajectory, as one object does.
    _same_descent(descend(x0, GlideParams(CNalpha=0.5), ShearWind(), max_time=300.0, backend=backend),
                  descend(x0, ParamsBatch(CNalpha=0.5), WindBatch.shear(), max_time=300.0, backend=backend))


def test_advance_takes_batches_with_control_and_clocks():
    rng = np.random.default_rng(4)
    n = 70
    x = initial_state(rng.uniform(0.0, 0.2, n))
    t = rng.uniform(0.0, 5.0, n)
    control = rng.uniform(-0.05, 0.05, (n, 2))
    amp, omega = rng.uniform(0, 0.3, n), rng.uniform(0.05, 2.0, n)
    cna = rng.uniform(0.45, 0.65, n)
    for backend in ("numba", "numpy"):
        a = advance(x, t, [GlideParams(CNalpha=c) for c in cna],
                    [AltitudePeriodicWind(amplitude=p, omega=w) for p, w in zip(amp, omega)],
                    n_steps=40, control=control, backend=backend)
        b = advance(x, t, ParamsBatch(CNalpha=cna), WindBatch.altitude_periodic(amplitude=amp, omega=omega),
                    n_steps=40, control=control, backend=backend)
        for name in ("states", "times", "status", "max_abs_theta"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert not np.array_equal(a.states, x)


def test_integrators_check_batch_lengths_and_refuse_batches_where_one_wind_is_taken():
    x0 = initial_state(np.zeros(3))
    with pytest.raises(ValueError, match=r"ParamsBatch must hold one value per trajectory \(3\) or one for all, got 2"):
        descend(x0, ParamsBatch(CNalpha=[0.5, 0.6]))
    with pytest.raises(ValueError, match=r"WindBatch must hold one wind per trajectory \(3\) or one for all, got 2"):
        descend(x0, None, WindBatch.altitude_periodic(omega=[0.1, 0.2]))
    with pytest.raises(ValueError, match="cross_levels takes one wind for the whole batch"):
        cross_levels(x0, [10.0], None, WindBatch.altitude_periodic())
    with pytest.raises(ValueError, match="integrate takes one wind for the whole batch"):
        integrate(x0, 1.0, None, WindBatch.altitude_periodic())
    with pytest.raises(ValueError, match="params must be a GlideParams, got ParamsBatch"):
        cross_levels(x0, [10.0], ParamsBatch(CNalpha=0.5))


def test_default_max_time_of_a_batch_is_that_of_its_sequence():
    alpha0 = np.radians([20.0, 30.0, 25.0])
    batch = ParamsBatch(alpha0=alpha0)
    assert default_max_time(0.0, 60.0, batch) == default_max_time(0.0, 60.0, list(batch))
    assert default_max_time(0.0, 60.0, batch) == 5 * 60.0 / math.cos(math.radians(30.0))


# --- the env's task ------------------------------------------------------------------------------------

def _task(n):
    task = GlideTask(make_config(), n)
    task.X[:] = initial_state(np.linspace(0.0, 0.15, n))
    task.target[:] = (40.0, 2.0)
    return task


def test_set_rows_batches_equal_objects_in_the_task():
    rng = np.random.default_rng(5)
    n = 70  # the parallel step kernel
    cna, amp, phase = rng.uniform(0.45, 0.65, n), rng.uniform(0.0, 0.3, n), rng.uniform(0.0, 6.0, n)
    a, b = _task(n), _task(n)
    a.set_rows(slice(None), params=[GlideParams(CNalpha=c) for c in cna],
               wind=[AltitudePeriodicWind(amplitude=p, phase=h) for p, h in zip(amp, phase)])
    b.set_rows(np.arange(n), params=ParamsBatch(CNalpha=cna), wind=WindBatch.altitude_periodic(amplitude=amp,
                                                                                                phase=phase))
    for name in ("P", "codes", "wp", "compilable"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.winds == b.winds
    actions = rng.uniform(-1, 1, (n, 2))
    for _ in range(5):
        ra, rb = a.step(actions), b.step(actions)
        np.testing.assert_array_equal(ra.obs, rb.obs)
        np.testing.assert_array_equal(a.X, b.X)


def test_set_rows_keeps_the_compilable_flags_and_refuses_without_writing():
    task = _task(4)

    def custom(x1, z1, t):
        return 0.5 + 0.0 * x1, 0.0 * x1, 0.0 * x1, 0.0 * x1

    task.set_rows([1], wind=custom)
    assert task.compilable.tolist() == [True, False, True, True] and not task._all_compilable
    assert task.winds[1] is custom and task.winds[0] is None
    task.set_rows(np.array([False, True, False, False]), wind=WindBatch.time_periodic(omega=0.2))
    assert task.compilable.all() and task._all_compilable
    assert task.winds[1] == TimePeriodicWind(omega=0.2) and task.codes.tolist() == [0, 2, 0, 0]
    before = {name: getattr(task, name).copy() for name in ("P", "codes", "wp", "compilable")}
    for kwargs, message in (({"params": ParamsBatch(CNalpha=[0.5, 0.6, 0.7]), "wind": custom}, "ParamsBatch must hold"),
                            ({"params": GlideParams(CNalpha=0.3), "wind": [None, 3.0]}, "wind must be None or a callable"),
                            ({"wind": WindBatch.altitude_periodic(omega=[0.1, 0.2, 0.3])}, "WindBatch must hold"),
                            ({"wind": [None]}, r"one wind per row \(2\), got 1")):
        with pytest.raises(ValueError, match=message):
            task.set_rows([0, 3], **kwargs)
        for name, value in before.items():
            np.testing.assert_array_equal(getattr(task, name), value)
    with pytest.raises(ValueError, match="rows must index the 4 parachutes"):
        task.set_rows([4], wind=None)


def test_numpy_path_of_the_task_flies_each_rows_params():
    """With one custom wind in the task, every row runs on the numpy backend, with its own row of P
    (a row's C_Nalpha set by set_rows counts there as in the kernel)."""
    def custom(x1, z1, t):
        return 1.0 + 0.0 * x1, 0.0 * x1, 0.0 * x1, 0.0 * x1

    n = 3
    task = _task(n)
    task.set_rows([0], wind=custom)
    task.set_rows([1, 2], params=ParamsBatch(CNalpha=[0.4, 0.7]), wind=WindBatch.altitude_periodic(omega=0.3))
    x0 = task.X.copy()
    task.step(np.zeros((n, 2)))
    for row, params, wind in ((1, GlideParams(CNalpha=0.4), AltitudePeriodicWind(omega=0.3)),
                              (2, GlideParams(CNalpha=0.7), AltitudePeriodicWind(omega=0.3))):
        want = advance(x0[row:row + 1], 0.0, params, wind, dt=task.cfg["substep_dt"], n_steps=task.n_sub,
                       theta_limit=task.cfg["theta_limit"], phi_limit=task.cfg["phi_limit"],
                       divergence_limit=task.cfg["rate_limit"], backend="numpy").states
        np.testing.assert_allclose(task.X[row], want[0], rtol=1e-13, atol=1e-15)


# --- the footprint -------------------------------------------------------------------------------------

def test_footprint_descend_equals_the_object_path():
    """FootprintInputs.descend hands the drawn arrays over as batches; flying the same drops with a
    GlideParams and an AltitudePeriodicWind per drop (the former path) lands them on the same bits."""
    inputs = FootprintInputs(wind_amplitude=Uniform(0.0, 0.2), wind_omega=Uniform(0.05, 0.6),
                             wind_phase=Uniform(0.0, 2 * math.pi), CNalpha=Normal(0.552, 0.03), x0=Normal(0.0, 1.0))
    n = 200
    drawn = inputs.draw(n, np.random.default_rng(6))
    got = inputs.descend(drawn)
    x0 = initial_state(drawn["theta0"], inputs.params)
    x0[:, 3] += drawn["x0"]
    x0[:, 4] += drawn["y0"]
    params = [inputs.params.replace(CNalpha=c) for c in drawn["CNalpha"].tolist()]
    winds = [AltitudePeriodicWind(*v) for v in zip(*(drawn[f].tolist() for f in inputs.WIND_FIELDS))]
    want = descend(x0, params, winds, z_ground=inputs.z_ground, dt=inputs.dt, max_time=inputs.resolved_max_time)
    _same_descent(got, want)
    assert got.counts()["LANDED"] == n
    assert inputs.params_batch(drawn).CNalpha.tolist() == drawn["CNalpha"].tolist()
    fixed = FootprintInputs(wind_mean=Fixed(0.8))
    assert list(fixed.wind_batch(fixed.draw(2, np.random.default_rng(0)))) == [AltitudePeriodicWind(mean=0.8)] * 2


def test_params_fields_are_the_kernel_layout():
    p = GlideParams(R1=0.11, R2=0.12, k=1.3, i=1.4, alpha0=0.4, CT0=0.6, CTalpha=-0.2, CNalpha=0.5)
    assert FIELDS == ("R1", "R2", "k", "i", "alpha0", "CT0", "CTalpha", "CNalpha")
    np.testing.assert_array_equal(ParamsBatch.from_params(p).as_array()[0], p.as_array())
