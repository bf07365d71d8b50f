"""What a parachute can learn of an altitude-periodic wind on its way down, from its observations alone.

The guidance baseline predicts the wind over the rest of the descent from the wind it feels now. In
the randomised winds of ``ParachuteGlideGusty-v0`` (V_w = m + A sin(omega z1 + phase), a new omega, A
and phase per episode) that prediction is off by up to A, i.e. 0.3 V0* over tens of time units: a
landing error of several L that no controller reading one observation can know of. The law has one
unknown that one observation cannot give, omega; two consecutive ones do. With s = V_w - m and
c = dV_w/dz1 (both observed),

    ds/dz1 = c,    dc/dz1 = -omega^2 s,

so over each control interval  Delta c = -omega^2 * integral(s dz1),  the integral taken by the
corrected trapezoid rule from the s and c at its ends (error O((omega dz)^4)). :class:`WindIdentifier`
fits omega^2 to all intervals of the episode so far (least squares through the origin), and then
knows the whole law: A^2 = s^2 + c^2 / omega^2, and the mean wind over the remaining height h,

    W = m + s sin(omega h) / (omega h) + c h (1 - cos(omega h)) / (omega h)^2,

which tends to the guidance's own extrapolation m + s + c h / 2 as omega -> 0. Until the second
observation of an episode, W is the wind felt now. The mean m is the config's (the presets
randomise omega, A and phase, not m). Nothing here reads the true wind: the estimate is what any
controller of the env could compute, which the planner (:mod:`agents.planner`) is not limited to.

An episode starts, for the identifier, at an observation higher than the one before (a parachute
descends; every reset puts it back at the drop height): it needs no reset signal, so a stateful
policy built on it works under any client's autoreset. (A parachute that climbs for a moment starts
its fit anew, which costs it one interval.)

>>> import gymnasium as gym, numpy as np, parachute_env
>>> from parachute_env.wind import AltitudePeriodicWind
>>> wind = AltitudePeriodicWind(amplitude=0.3, omega=0.45, phase=1.0)
>>> env = gym.make("ParachuteGlideGusty-v0")
>>> ident = WindIdentifier(env.unwrapped.config, 1)
>>> obs, _ = env.reset(seed=0, options={"wind": wind})
>>> for _ in range(3):
...     features = ident.update(obs[None])
...     obs, *_ = env.step(np.zeros(2, np.float32))
>>> float(np.round(ident.update(obs[None])[0, 1], 3))  # omega
0.45
"""

from __future__ import annotations

import numpy as np

from parachute_env.envs.task import WIND_OBS_CLIP, make_config
from parachute_env.wind import AltitudePeriodicWind

__all__ = ["WindIdentifier", "FEATURE_NAMES", "OMEGA_MAX", "read_law_ahead", "wind_ahead"]

#: The identified quantities :meth:`WindIdentifier.update` returns, per parachute, in this order.
FEATURE_NAMES = ("wind_ahead", "omega", "amplitude")
#: omega is clipped to [0, OMEGA_MAX] (the paper's fastest law has omega = 2).
OMEGA_MAX = 4.0
H, WIND, SHEAR = 11, 12, 13  # observation indices (parachute_env.envs.task.OBS_NAMES)


def wind_ahead(mean, s, c, h, omega):
    """Mean of the law m + s cos(omega y) + (c / omega) sin(omega y) over the height y in [0, h] that
    remains (the law whose deviation from the mean is ``s`` and whose shear is ``c`` here): the
    module's closed form, m + s + c h / 2 as omega -> 0. Broadcasts over its arguments."""
    hr = np.maximum(h, 0.0)
    x = omega * hr
    return mean + s * np.sinc(x / np.pi) + 0.5 * c * hr * np.sinc(x / (2.0 * np.pi)) ** 2


def read_law_ahead(obs: np.ndarray, mean, omega) -> np.ndarray:
    """What the guidance of a flight in a known law (mean ``mean``, ``omega`` per row) reads: ``obs``
    (float64 copy) with the wind replaced by the law's mean wind ahead (:func:`wind_ahead`; the wind
    felt where omega is 0), clipped as the identifier's column is, and the shear by 0, as
    :meth:`WindIdentifier.guidance_obs` substitutes them. The planner's and the predictor-corrector's
    rollouts fly it."""
    o = np.array(obs, dtype=np.float64, copy=True)
    ahead = np.where(omega > 1e-9, wind_ahead(mean, o[:, WIND] - mean, o[:, SHEAR], o[:, H], omega), o[:, WIND])
    o[:, WIND] = np.clip(ahead, -WIND_OBS_CLIP, WIND_OBS_CLIP)
    o[:, SHEAR] = 0.0
    return o


class WindIdentifier:
    """Least-squares identification of each parachute's altitude-periodic wind (see the module).

    Parameters
    ----------
    config : dict
        The env config (``env.unwrapped.config``); its ``wind`` must be an
        :class:`~parachute_env.wind.AltitudePeriodicWind` (randomised or not) or None (calm air).
    n : int
        Number of parachutes observed together; a batch of another size starts them all anew.
    """

    def __init__(self, config: dict, n: int = 1):
        cfg = make_config(config)
        wind = cfg["wind"]
        if wind is not None and not isinstance(wind, AltitudePeriodicWind):
            raise ValueError(f"WindIdentifier needs an AltitudePeriodicWind or calm air (None), got {wind!r}")
        #: The wind's mean m the law is identified about: the config's (a number), or one per
        #: parachute once :meth:`set_mean` gave some of them another (an (n,) array).
        self.mean = self._config_mean = 0.0 if wind is None else float(wind.mean)
        self._resize(int(n))

    def _resize(self, n: int) -> None:
        self.n = n
        self.mean = self._config_mean  # a batch of another size starts from the config's mean
        self._prev = np.full((n, 3), np.nan)  # h, s, c of the last observation
        self._sxx = np.zeros(n)
        self._sxy = np.zeros(n)
        self.count = np.zeros(n, dtype=np.int64)  # intervals fitted in the current episode
        self._omega = np.zeros(n)
        self._amplitude = np.zeros(n)

    def set_mean(self, rows, mean) -> None:
        """Identify the laws of parachutes ``rows`` (indices or a mask) about the mean wind ``mean``
        (one value, or one per row) instead of the config's: a forecast's mean, told per episode."""
        m = np.array(np.broadcast_to(self.mean, (self.n,)), dtype=np.float64)
        m[rows] = np.asarray(mean, dtype=np.float64)
        if not np.all(np.isfinite(m)):
            raise ValueError(f"the wind's mean must be finite, got {mean!r}")
        self.mean = m

    def restart(self, rows) -> None:
        """Start the fits of parachutes ``rows`` (indices or a mask) anew at their next observation,
        as an observation higher than the last does (a new episode told by a reset)."""
        self._prev[rows] = np.nan

    @property
    def feature_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of :meth:`update`'s columns (for an observation Box)."""
        return (np.array([-WIND_OBS_CLIP, 0.0, 0.0], np.float32),
                np.array([WIND_OBS_CLIP, OMEGA_MAX, WIND_OBS_CLIP], np.float32))

    def update(self, obs: np.ndarray) -> np.ndarray:
        """Take the next observation of every parachute (shape (n, 14)); return (n, 3): the mean
        wind predicted over the remaining height, omega and the amplitude A (FEATURE_NAMES)."""
        o = np.asarray(obs, dtype=np.float64)
        if o.ndim != 2 or o.shape[1] <= SHEAR:
            raise ValueError(f"obs must have shape (n, 14), got {o.shape}")
        if o.shape[0] != self.n:
            self._resize(o.shape[0])
        h, s, c = o[:, H], o[:, WIND] - self.mean, o[:, SHEAR]
        start = ~(h <= self._prev[:, 0])  # higher than before, or no observation before (NaN)
        self._sxx[start] = self._sxy[start] = 0.0
        self.count[start] = 0
        go = ~start
        if go.any():
            h0, s0, c0 = self._prev[go].T
            dz = h0 - h[go]  # the descent over the interval (z1 grows downward)
            integral = dz * (s0 + s[go]) / 2.0 + dz * dz * (c0 - c[go]) / 12.0
            self._sxx[go] += integral * integral
            self._sxy[go] -= integral * (c[go] - c0)
            self.count[go] += 1
        self._prev[:] = np.stack([h, s, c], axis=1)
        fitted = (self.count > 0) & (self._sxx > 1e-12)
        omega2 = np.where(fitted, self._sxy / np.where(fitted, self._sxx, 1.0), 0.0)
        omega2 = np.clip(omega2, 0.0, OMEGA_MAX ** 2)
        omega = np.sqrt(omega2)
        self._omega = omega
        ahead = np.where(fitted, wind_ahead(self.mean, s, c, h, omega), self.mean + s)  # not known yet: felt now
        amplitude = np.where(omega > 1e-9, np.hypot(s, c / np.maximum(omega, 1e-9)), np.abs(s))
        self._amplitude = amplitude
        out = np.stack([np.clip(ahead, -WIND_OBS_CLIP, WIND_OBS_CLIP), omega,
                        np.clip(amplitude, 0.0, WIND_OBS_CLIP)], axis=1)
        return out

    def laws(self, z1: np.ndarray) -> np.ndarray:
        """The identified law of every parachute as the kernel's wind parameters (n, 4): mean,
        amplitude, omega, phase of m + A sin(omega z1 + phase), from the last :meth:`update` at the
        parachutes' altitudes ``z1``. Before omega is known (one observation, or no amplitude to
        see) the law is the wind felt now, held constant."""
        h, s, c = self._prev.T
        omega = self._omega
        known = omega > 1e-9
        theta = np.where(known, np.arctan2(s, c / np.where(known, omega, 1.0)),
                         np.where(s >= 0.0, np.pi / 2, -np.pi / 2))
        phase = theta - np.where(known, omega, 0.0) * np.asarray(z1, dtype=float)
        mean = np.array(np.broadcast_to(self.mean, (self.n,)), dtype=np.float64)
        return np.stack([mean, self._amplitude, np.where(known, omega, 0.0), phase], axis=1)

    def observe(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Take the next observation(s), one (14,) or a batch (n, 14); return what an agent with the
        identified wind sees (the observation with :data:`FEATURE_NAMES` appended, in its dtype) and
        what the guidance should read (:meth:`guidance_obs`), both shaped like ``obs``."""
        o = np.asarray(obs)
        batch = o[None] if o.ndim == 1 else o
        features = self.update(batch)
        seen = np.concatenate([batch, features.astype(batch.dtype)], axis=1)
        guided = self.guidance_obs(batch, features)
        return (seen[0], guided[0]) if o.ndim == 1 else (seen, guided)

    def guidance_obs(self, obs: np.ndarray, features: np.ndarray) -> np.ndarray:
        """``obs`` with the wind replaced by the predicted mean wind ahead and the shear by 0: what
        the guidance law, which holds its wind input over the rest of the descent, should read."""
        g = np.array(obs, dtype=np.float64, copy=True)
        g[..., WIND] = features[..., 0]
        g[..., SHEAR] = 0.0
        return g
