"""Drawing of a ParachuteGlide episode: a side view (x1 against z1, z1 downward) and a top view
(x1, y1), with the trajectory so far, the canopy-payload axis, the target and the wind profile.

matplotlib (the ``plot`` extra) draws on an Agg canvas, so ``rgb_array`` works without a display.
"""

from __future__ import annotations

import numpy as np

from .dynamics import PHI, PSI, THETA, X1, Y1, Z1, dcm, evaluate_wind

WIDTH, HEIGHT, DPI = 960, 480, 96


class GlideRenderer:
    def __init__(self, config: dict, human: bool = False, fps: int = 30):
        try:
            import matplotlib
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure
        except ImportError as exc:  # pragma: no cover - the plot extra is missing
            raise ImportError("rendering needs matplotlib: pip install 'parachute-glide[plot]'") from exc
        self.config = config
        self.human = human
        self.fps = fps
        self.fig = Figure(figsize=(WIDTH / DPI, HEIGHT / DPI), dpi=DPI)
        self.canvas = FigureCanvasAgg(self.fig)
        self.side, self.top = self.fig.subplots(1, 2)
        self.fig.subplots_adjust(left=0.07, right=0.98, bottom=0.12, top=0.9, wspace=0.25)
        self._window = None
        self._matplotlib = matplotlib

    def draw(self, history: np.ndarray, target: np.ndarray, wind, t: float) -> np.ndarray:
        zg = self.config["z_ground"]
        x, y, z = history[:, X1], history[:, Y1], history[:, Z1]
        last = history[-1]
        # The canopy sits a distance 1 (= L) from the payload along -z body.
        axis = dcm(last[THETA], last[PHI], last[PSI])[2]
        canopy = last[[X1, Y1, Z1]] - axis

        xs = np.concatenate([x, [target[0], canopy[0], 0.0]])
        lo, hi = xs.min() - 5.0, xs.max() + 5.0
        side = self.side
        side.clear()
        side.set_title(f"side view   t = {t:6.1f}   h = {zg - last[Z1]:5.1f}")
        side.plot(x, z, color="tab:blue", lw=1.2)
        side.plot([last[X1], canopy[0]], [last[Z1], canopy[2]], color="k", lw=2)
        side.plot(canopy[0], canopy[2], marker=(3, 0, 0), ms=14, color="tab:orange")
        side.plot(last[X1], last[Z1], "ks", ms=4)
        side.axhline(zg, color="tab:brown", lw=2)
        side.plot(target[0], zg, "rv", ms=10)
        # Wind profile V_w(z1) at the left edge, drawn as arrows along +x1 (a wind with a direction
        # chi: its x1 component, V_w cos chi, at the payload's along-wind coordinate).
        zz = np.linspace(0.0, zg, 9)
        if wind is not None:
            chi = float(getattr(wind, "direction", 0.0) or 0.0) if hasattr(wind, "along") else 0.0
            if chi:
                s = last[X1] * np.cos(chi) + last[Y1] * np.sin(chi)
                V = evaluate_wind(wind.along, np.full(zz.shape, s), zz, np.full(zz.shape, t))[0] * np.cos(chi)
            else:
                V = evaluate_wind(wind, np.full(zz.shape, last[X1]), zz, np.full(zz.shape, t))[0]
            scale = 0.08 * (hi - lo) / max(1e-9, float(np.max(np.abs(V))))
            side.quiver(np.full(zz.shape, lo + 1.0), zz, V * scale, np.zeros_like(V), angles="xy",
                        scale_units="xy", scale=1.0, color="tab:green", width=0.004)
        side.set_xlim(lo, hi)
        side.set_ylim(zg + 3.0, -3.0)  # z1 grows downward
        side.set_xlabel("x1 [L]")
        side.set_ylabel("z1 [L] (down)")

        top = self.top
        top.clear()
        top.set_title("top view")
        top.plot(x, y, color="tab:blue", lw=1.2)
        top.plot(last[X1], last[Y1], "ks", ms=4)
        top.plot(target[0], target[1], "r+", ms=14, mew=2)
        top.plot(0.0, 0.0, "kx", ms=6)
        ys = np.concatenate([y, [target[1], 0.0]])
        half = max(hi - lo, ys.max() - ys.min() + 10.0) / 2
        cy = 0.5 * (ys.max() + ys.min())
        top.set_xlim(lo, lo + 2 * half)
        top.set_ylim(cy - half, cy + half)
        top.set_aspect("equal", adjustable="box")
        top.set_xlabel("x1 [L]")
        top.set_ylabel("y1 [L]")

        self.canvas.draw()
        frame = np.asarray(self.canvas.buffer_rgba())[..., :3].copy()
        if self.human:
            self._show(frame)
        return frame

    def _show(self, frame: np.ndarray) -> None:
        import matplotlib.pyplot as plt

        if self._window is None:
            plt.ion()
            fig = plt.figure(figsize=(WIDTH / DPI, HEIGHT / DPI), dpi=DPI)
            ax = fig.add_axes([0, 0, 1, 1])
            ax.axis("off")
            self._window = (fig, ax.imshow(frame))
        else:
            self._window[1].set_data(frame)
        plt.pause(1.0 / self.fps)

    def close(self) -> None:
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window[0])
            self._window = None
