"""The Delta explorer: one closed-loop cycle re-run on every change of the controller, its
gains, the peak acceleration, the payload or the reading's settings, and redrawn (the tracking
error, the torques against the limit, the replay).

In Jupyter with ipywidgets (``pip install ".[notebooks]"``) :meth:`DeltaExplorer.show`
displays sliders; without it (or when the docs are built, ``PKM_PIN_DOCS=1``) it shows the
static figures of the current settings, with a one-line hint. The same object is driven from
code: :meth:`DeltaExplorer.update` runs a cycle with changed settings, and a test sets the
widgets' values as a person would.
"""

from __future__ import annotations

import os
import time
from dataclasses import fields, replace

import numpy as np

from ..control.registry import make_controller, setup_gains
from ..control.sensors import SensorModel
from ..description.setup import Scenario
from ..models.kinematics import MEASURED_FK_TOL
from ..models.simplified import SimplifiedModel
from ..robot import load_robot, robot_setup, setup_friction
from ..sim.closed_loop import simulate
from ..sim.reading import LEVELS, Reading
from ..sim.runs import Run
from ..studies.scenarios import hold_feedforward, plant_options, scenario_reference
from .plots import plot_torques, plot_tracking

HINT = 'Static figures: pip install ".[notebooks]" (ipywidgets) and run this notebook for sliders.'
DOCS_HINT = 'Static figures (no live kernel here): pip install ".[notebooks]", run it for sliders.'


def widgets_available() -> bool:
    """ipywidgets importable and not building the docs (whose pages have no live kernel)."""
    if os.environ.get("PKM_PIN_DOCS") == "1":
        return False
    try:
        import ipywidgets  # noqa: F401
    except ImportError:
        return False
    return True


class DeltaExplorer:
    """One cycle of the robot's pick-and-place, closed loop on its plant, under settings a
    person changes.

    Attributes:
        settings: controller, accel_g [G], payload_kg [kg], gains (name -> value, the setup's
            by default), reading (:class:`~pkm_pin.sim.reading.Reading`).
        run: the last run; figures: its (tracking, torques) figures.
        runs: how many cycles were run; last_wall_s: the wall time of the last update [s]
            (run, figures and replay page).
    """

    def __init__(self, robot: str = "delta", controller: str = "ff-st-smc",
                 accel_g: float = 5.0, payload_kg: float = 0.0):
        self.robot_name = robot
        self.setup = robot_setup(robot)
        self._robots: dict[float, object] = {}
        self.settings = {"controller": controller, "accel_g": float(accel_g),
                         "payload_kg": float(payload_kg), "gains": self._default_gains(controller),
                         "reading": Reading()}
        self.run: Run | None = None
        self.figures: tuple = ()
        self.runs = 0
        self.last_wall_s = float("nan")
        self.controls: dict = {}
        self._outputs = None
        self._t0 = 0.0

    # -- the model -------------------------------------------------------------------------
    def _robot(self, payload: float):
        if payload not in self._robots:
            self._robots[payload] = load_robot(self.robot_name, payload=payload,  # [plant] too
                                               friction=setup_friction(self.setup),
                                               **plant_options(self.setup))
        return self._robots[payload]

    def _default_gains(self, controller: str) -> dict[str, float]:
        """The setup's gains of ``controller``, one value each (its first joint's: a slider sets
        every joint)."""
        g = setup_gains(self._robot(0.0), controller)
        return {f.name: float(getattr(g, f.name)[0]) for f in fields(g)}

    def update(self, **changes) -> Run:
        """Run one cycle with the settings changed (``controller``, ``accel_g``, ``payload_kg``,
        ``gains``: a dict, ``reading``: a Reading or a dict of its fields) and redraw."""
        t0 = time.perf_counter()
        if "controller" in changes and "gains" not in changes:
            changes["gains"] = self._default_gains(changes["controller"])
        if isinstance(changes.get("reading"), dict):
            changes["reading"] = replace(self.settings["reading"], **changes["reading"])
        self.settings.update(changes)
        s = self.settings
        rd: Reading = s["reading"]
        robot = self._robot(s["payload_kg"])
        setup = self.setup
        sc = Scenario(id=0, payload=s["payload_kg"], cycles=1, table="", accel_g=s["accel_g"],
                      speed=float(setup.sweep.speed(s["accel_g"])))
        model = SimplifiedModel(robot.params, robot.kin, split=rd.split_value(setup.model_split),
                                payload=s["payload_kg"] if rd.payload_known
                                else setup.model_payload)
        base = setup_gains(robot, s["controller"])
        ctl = make_controller(s["controller"], model, replace(base, **s["gains"]),
                              anti_windup=rd.anti_windup)
        traj = scenario_reference(robot, setup, sc, 1, rd.cycle)
        counts = setup.counts_per_rev
        noise = 0.0 if counts is None else rd.encoder_noise * 2 * 3.141592653589793 / counts
        sensors = SensorModel.from_setup(setup, noise_std=noise, seed=rd.noise_seed,
                                         velocity_estimator=rd.velocity)
        ff = hold_feedforward(model, traj, robot, rd.feedforward) if ctl.has_feedforward \
            else None
        self.run = simulate(robot, ctl, traj, sensors=sensors, reading=rd, feedforward=ff,
                            scenario={"id": f"{s['accel_g']:g}G"})
        self.runs += 1
        self.figures = (plot_tracking([self.run]), plot_torques([self.run]))
        self._redraw()
        self.last_wall_s = time.perf_counter() - t0
        return self.run

    def summary(self) -> str:
        """One line: the settings and the run's figures."""
        m = self.run.metrics()
        s = self.settings
        return (f"{s['controller']}, {s['accel_g']:g} G, {s['payload_kg'] * 1e3:.0f} g, "
                f"{s['reading'].label()}: RMSE_T {m.rmse_T_mm:.4f} mm, peak |Γ| "
                f"{m.tau_max:.1f} N m, saturated {100 * m.saturated_fraction:.0f} %")

    # -- the display -----------------------------------------------------------------------
    def _redraw(self) -> None:
        """The figures as PNG images and the replay page as HTML, into the widgets (no Output
        widget: a kernel sends each as one state update)."""
        if self._outputs is None:
            return
        from .plots import _figure_png
        from .viz import jupyter_replay

        text, images, replay = self._outputs
        took = f" (updated in {time.perf_counter() - self._t0:.2f} s)" if self._t0 else ""
        text.value = self.summary() + took
        for image, fig in zip(images, self.figures, strict=True):
            image.value = _figure_png(fig)
        replay.value = jupyter_replay(self.run, height=360).data

    def widget(self):
        """The sliders and the outputs (ipywidgets), built once."""
        import ipywidgets as w

        s = self.settings
        ctl = w.Dropdown(options=list(self.setup.scenario_controllers), value=s["controller"],
                         description="controller")
        accel = w.FloatSlider(value=s["accel_g"], min=2.5, max=30.0, step=0.5,
                              description="peak [G]", continuous_update=False)
        payload = w.IntSlider(value=round(s["payload_kg"] * 1e3), min=0, max=300, step=10,
                              description="payload [g]", continuous_update=False)
        reading = {}
        for name, levels in LEVELS.items():
            value = getattr(s["reading"], name)
            reading[name] = w.Dropdown(options=[(str(v), v) for v in levels], value=value,
                                       description=name)
        reading["encoder_noise"] = w.FloatSlider(value=s["reading"].encoder_noise, min=0.0,
                                                 max=3.0, step=0.5, description="noise [counts]",
                                                 continuous_update=False)
        gains_box = w.VBox()
        self.controls = {"controller": ctl, "accel_g": accel, "payload_g": payload,
                         "gains": {}, **{f"reading.{k}": v for k, v in reading.items()}}

        def gain_sliders():
            sliders = {}
            for name, v in s["gains"].items():
                sliders[name] = w.FloatLogSlider(value=v, base=10, min=_log10(v) - 1,
                                                 max=_log10(v) + 1, step=0.05, description=name,
                                                 continuous_update=False)
                sliders[name].observe(lambda ch, n=name: self._on_change(
                    gains={**self.settings["gains"], n: ch["new"]}), names="value")
            self.controls["gains"] = sliders
            gains_box.children = list(sliders.values())

        def on_controller(ch):
            self._on_change(controller=ch["new"])
            gain_sliders()

        ctl.observe(on_controller, names="value")
        accel.observe(lambda ch: self._on_change(accel_g=ch["new"]), names="value")
        payload.observe(lambda ch: self._on_change(payload_kg=ch["new"] / 1e3), names="value")
        for name, widget in reading.items():
            widget.observe(lambda ch, n=name: self._on_change(reading={n: ch["new"]}),
                           names="value")
        gain_sliders()
        text = w.Label()
        images = (w.Image(format="png", layout=w.Layout(width="100%")),
                  w.Image(format="png", layout=w.Layout(width="100%")))
        replay = w.HTML()
        self._outputs = (text, images, replay)
        left = w.VBox([w.HTML("<b>run</b>"), ctl, accel, payload, w.HTML("<b>gains</b>"),
                       gains_box])
        right = w.VBox([w.HTML("<b>the reading</b>"), *reading.values()])
        return w.VBox([w.HBox([left, right]), text, *images, replay])

    def _on_change(self, **changes) -> None:
        self._t0 = time.perf_counter()
        self.update(**changes)

    def show(self):
        """Sliders in Jupyter with ipywidgets; else the static figures and replay of the
        current settings with a one-line hint (returned for display)."""
        if self.run is None:
            self.update()
        if widgets_available():
            box = self.widget()
            self._redraw()
            return box
        from IPython.display import HTML, display

        from .viz import jupyter_replay

        print(DOCS_HINT if os.environ.get("PKM_PIN_DOCS") == "1" else HINT)
        print(self.summary())
        for f in self.figures:
            display(f)
        return HTML(jupyter_replay(self.run, height=360).data)


def _log10(x: float) -> float:
    import math

    return math.log10(x) if x > 0 else -3.0


class ModelErrorExplorer:
    """The simplified model against the plant at one state: a plate position, a Cartesian
    acceleration (magnitude and direction, zero velocity) and the model's forearm split; per
    joint, the gravity term (the torque at rest) and the inertial term (the rest) of each.

    Attributes:
        settings: X_mm (plate position [mm]), accel_g [G], direction ("+x" ... "-z"),
            split, payload_kg; last: the torques of the last update (dict of arrays [N m]).
    """

    DIRECTIONS = ("+x", "-x", "+y", "-y", "+z", "-z")

    def __init__(self, robot: str = "delta", payload_kg: float = 0.0):
        self.robot = load_robot(robot, payload=payload_kg)
        self.settings = {"X_mm": [0.0, 0.0, -450.0], "accel_g": 10.0, "direction": "+x",
                         "split": 0.5, "payload_kg": float(payload_kg)}
        self.last: dict = {}
        self.figure = None
        self.controls: dict = {}
        self._image = None
        self.runs = 0

    def update(self, **changes) -> dict:
        """Recompute with the settings changed and redraw; returns the torques (the plant's and
        the model's, each as gravity + inertial = total) [N m]."""
        import numpy as np

        from ..reference.motion import G0

        self.settings.update(changes)
        s = self.settings
        X = np.asarray(s["X_mm"], dtype=float) / 1e3
        axis = "xyz".index(s["direction"][1])
        Xdd = np.zeros(3)
        Xdd[axis] = (1.0 if s["direction"][0] == "+" else -1.0) * s["accel_g"] * G0
        rob = self.robot
        model = SimplifiedModel(rob.params, rob.kin, split=s["split"], payload=s["payload_kg"])
        q, qd, qdd = rob.kin.joint_motion(X, np.zeros(3), Xdd)
        zero = np.zeros_like(q)
        out = {}
        for name, f in (("plant", rob.plant.inverse_dynamics), ("model", model.inverse_dynamics)):
            g, total = f(q, zero, zero), f(q, qd, qdd)
            out[name] = {"gravity": g, "inertial": total - g, "total": total}
        self.last = out
        self.runs += 1
        self.figure = self._plot()
        if self._image is not None:
            from .plots import _figure_png

            self._image.value = _figure_png(self.figure)
        return out

    def _plot(self):
        import numpy as np
        from matplotlib.figure import Figure

        fig = Figure(figsize=(10, 3.6))
        axes = fig.subplots(1, 3, sharey=False)
        n = len(self.last["plant"]["total"])
        x = np.arange(n)
        for ax, term in zip(axes, ("gravity", "inertial", "total"), strict=True):
            ax.bar(x - 0.2, self.last["plant"][term], 0.4, label="plant")
            ax.bar(x + 0.2, self.last["model"][term], 0.4, label=f"model, split {self.settings['split']:.2f}")
            ax.set_xticks(x, [f"q{j + 1}" for j in range(n)])
            ax.set_title(f"{term} [N m]")
            ax.axhline(0.0, color="k", lw=0.5)
        axes[0].legend(fontsize=8)
        s = self.settings
        fig.suptitle(f"X = ({', '.join(f'{v:.0f}' for v in s['X_mm'])}) mm, Ẍ = {s['accel_g']:g} G "
                     f"{s['direction']}, payload {s['payload_kg'] * 1e3:.0f} g")
        fig.tight_layout()
        return fig

    def widget(self):
        import ipywidgets as w

        s = self.settings
        sliders = {}
        for k, (lo, hi) in enumerate(((-100, 100), (-100, 100), (-500, -400))):
            sliders[f"X{k}"] = w.FloatSlider(value=s["X_mm"][k], min=lo, max=hi, step=5,
                                             description=f"{'xyz'[k]} [mm]",
                                             continuous_update=False)
            sliders[f"X{k}"].observe(lambda ch, k=k: self.update(
                X_mm=[ch["new"] if i == k else v for i, v in enumerate(self.settings["X_mm"])]),
                names="value")
        sliders["accel_g"] = w.FloatSlider(value=s["accel_g"], min=0.0, max=30.0, step=0.5,
                                           description="|Ẍ| [G]", continuous_update=False)
        sliders["direction"] = w.Dropdown(options=self.DIRECTIONS, value=s["direction"],
                                          description="direction")
        sliders["split"] = w.FloatSlider(value=s["split"], min=0.0, max=1.0, step=0.05,
                                         description="split", continuous_update=False)
        for key in ("accel_g", "direction", "split"):
            sliders[key].observe(lambda ch, key=key: self.update(**{key: ch["new"]}),
                                 names="value")
        self.controls = sliders
        self._image = w.Image(format="png", layout=w.Layout(width="100%"))
        self.update()
        return w.VBox([w.HBox([w.VBox(list(sliders.values())[:3]),
                               w.VBox(list(sliders.values())[3:])]), self._image])

    def show(self):
        """Sliders with ipywidgets; else the figure of the current settings and a hint."""
        if widgets_available():
            return self.widget()
        print(DOCS_HINT if os.environ.get("PKM_PIN_DOCS") == "1" else HINT)
        self.update()
        return self.figure


class _Prestressed:
    """A controller of the protocol with a chosen prestress added: its torque plus N(q) λ, N the
    robot.s internal-force basis at the measured angles (n x r) and λ [N m] the chosen internal
    torque. The added torque moves nothing (N spans the torques the closures absorb): it only
    loads the rods, unless eq. 52 projects it away after ``torque``."""

    def __init__(self, inner, robot, internal_Nm: float):
        self.inner, self.robot, self.internal = inner, robot, float(internal_Nm)
        self.name = getattr(inner, "name", type(inner).__name__)
        self.gains = getattr(inner, "gains", None)

    def __getattr__(self, attr):  # model, ff, ... as the wrapped controller's
        return getattr(self.inner, attr)

    def reset(self, ctx):
        self.inner.reset(ctx)

    def torque(self, k, q, qd):
        tau = self.inner.torque(k, q, qd)
        if self.internal == 0.0:
            return tau
        # At the measured angles, as the loop's eq. 52 (the measured pose, loosely closed).
        N = self.robot.internal_basis(q, self.robot.kin.fk(q, tol=MEASURED_FK_TOL))
        return tau + N @ np.full(N.shape[1], self.internal)


class Spider4Explorer:
    """The SPIDER4's internal forces: a segment of a scenario closed loop, with a chosen
    prestress (an internal torque added to the controller's, [N m]), eq. 52 on or off and
    encoder noise on or off; the internal torque, the rods' prestress and the replay, whose rods
    are coloured by their prestress.

    Attributes:
        settings: controller, scenario, seconds [s], prestress [N m], eq52 (bool), noise [rad];
            run: the last run; figure: its internal torque and rod forces.
    """

    def __init__(self, controller: str = "pidff", scenario: int = 2, seconds: float = 0.3):
        from ..studies.scenarios import scenario_plan

        setup = robot_setup("spider4")
        self.robot = load_robot("spider4", friction=setup_friction(setup), **plant_options(setup))
        self.setup = self.robot.setup
        self.settings = {"controller": controller, "scenario": scenario,
                         "seconds": float(seconds), "prestress": 0.0, "eq52": False,
                         "noise": 0.0}
        self._plan = scenario_plan
        self._traj: dict = {}
        self.run: Run | None = None
        self.figure = None
        self.controls: dict = {}
        self._outputs = None
        self.runs = 0

    def _reference(self):
        s = self.settings
        key = (s["scenario"], s["seconds"])
        if key not in self._traj:
            sc = self.setup.scenarios[s["scenario"]]
            tr = self._plan(self.robot, self.setup, sc).discretize(self.setup.control_period)
            k = max(2, round(s["seconds"] / self.setup.control_period))
            tr.t, tr.X, tr.Xd, tr.Xdd = (a[:k] for a in (tr.t, tr.X, tr.Xd, tr.Xdd))
            tr.to_joint_space(self.robot)
            self._traj[key] = tr
        return self._traj[key]

    def update(self, **changes) -> Run:
        """Run the segment with the settings changed and redraw."""
        from ..control.registry import controller_for

        self.settings.update(changes)
        s = self.settings
        sensors = SensorModel.from_setup(self.setup, noise_std=s["noise"], seed=1)
        ctl = _Prestressed(controller_for(self.robot, s["controller"]), self.robot,
                           s["prestress"])
        self.run = simulate(self.robot, ctl, self._reference(), sensors=sensors,
                            project_redundancy=s["eq52"])
        self.runs += 1
        self.figure = self._plot()
        self._redraw()
        return self.run

    def summary(self) -> str:
        m = self.run.metrics()
        s = self.settings
        return (f"{s['controller']}, scenario {s['scenario']}, prestress "
                f"{s['prestress']:g} N m, eq. 52 "
                f"{'on' if s['eq52'] else 'off'}, noise {s['noise']:g} rad: internal torque RMS "
                f"{m.internal_torque_rms:.3g} N m, prestress RMS {m.internal_rod_force_rms:.3g} N,"
                f" RMSE_T {m.rmse_T_mm:.4f} mm")

    def _plot(self):
        from matplotlib.figure import Figure

        run = self.run
        fig = Figure(figsize=(10, 5))
        ax1, ax2 = fig.subplots(2, 1, sharex=True)
        ax1.plot(run.t, run.tau_internal, lw=0.8)
        ax1.set_ylabel("internal torque [N m]")
        ax2.plot(run.t, run.rod_force_internal, lw=0.6)
        ax2.set_ylabel("prestress per rod [N]")
        ax2.set_xlabel("t [s]")
        ax1.set_title(self.summary().split(": ")[0])
        fig.tight_layout()
        return fig

    def _redraw(self) -> None:
        if self._outputs is None:
            return
        from .plots import _figure_png
        from .viz import jupyter_replay

        text, image, replay = self._outputs
        text.value = self.summary()
        image.value = _figure_png(self.figure)
        replay.value = jupyter_replay(self.run, height=360).data

    def widget(self):
        import ipywidgets as w

        s = self.settings
        c = {"controller": w.Dropdown(options=list(self.setup.scenario_controllers),
                                      value=s["controller"], description="controller"),
             "scenario": w.Dropdown(options=sorted(self.setup.scenarios), value=s["scenario"],
                                    description="scenario"),
             "prestress": w.FloatSlider(value=s["prestress"], min=-20.0, max=20.0, step=1.0,
                                        description="prestress [N m]", continuous_update=False),
             "eq52": w.Checkbox(value=s["eq52"], description="eq. 52 (projection)"),
             "noise": w.Dropdown(options=[("none", 0.0), ("2e-5 rad", 2e-5)], value=s["noise"],
                                 description="encoder noise")}
        for key, widget in c.items():
            widget.observe(lambda ch, key=key: self.update(**{key: ch["new"]}), names="value")
        self.controls = c
        self._outputs = (w.Label(), w.Image(format="png", layout=w.Layout(width="100%")),
                         w.HTML())
        if self.run is None:
            self.update()
        else:
            self._redraw()
        return w.VBox([w.HBox(list(c.values())), *self._outputs])

    def show(self):
        """Widgets with ipywidgets; else the figure and replay of the current settings with a
        one-line hint."""
        if widgets_available():
            return self.widget()
        from IPython.display import HTML, display

        from .viz import jupyter_replay

        print(DOCS_HINT if os.environ.get("PKM_PIN_DOCS") == "1" else HINT)
        if self.run is None:
            self.update()
        print(self.summary())
        display(self.figure)
        return HTML(jupyter_replay(self.run, height=360).data)
