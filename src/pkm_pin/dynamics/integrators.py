"""Time integrators of the plant, behind a registry (``Plant(integrator=NAME)``).

An integrator advances (q, v) by one step h under a torque held constant (zero-order hold):
``step(acceleration, integrate, q, v, tau, h) -> (q, v)`` where ``acceleration(q, v, tau)`` is
the constrained forward dynamics and ``integrate(q, dq)`` the configuration update.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..registry import Registry

Acceleration = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
Integrate = Callable[[np.ndarray, np.ndarray], np.ndarray]
Step = Callable[[Acceleration, Integrate, np.ndarray, np.ndarray, np.ndarray, float],
                tuple[np.ndarray, np.ndarray]]

INTEGRATORS: Registry[Step] = Registry(
    "integrator", "add one with pkm_pin.dynamics.integrators.INTEGRATORS.register(name, step)")


@INTEGRATORS.register("rk4")
def rk4(acc: Acceleration, integ: Integrate, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
        h: float) -> tuple[np.ndarray, np.ndarray]:
    """Classic 4th-order Runge-Kutta on (q, v) (exactly order 4 on Euclidean trees)."""
    if integ is np.add:  # a Euclidean tree: the same sums on y = (q, v) stacked, half the calls
        return _rk4_stacked(acc, q, v, tau, h)
    a1 = acc(q, v, tau)
    v2 = v + 0.5 * h * a1
    q2 = integ(q, 0.5 * h * v)
    a2 = acc(q2, v2, tau)
    v3 = v + 0.5 * h * a2
    q3 = integ(q, 0.5 * h * v2)
    a3 = acc(q3, v3, tau)
    v4 = v + h * a3
    q4 = integ(q, h * v3)
    a4 = acc(q4, v4, tau)
    qn = integ(q, (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4))
    vn = v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return qn, vn


def _rk4_stacked(acc: Acceleration, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
                 h: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`rk4` with q + dq on y = (q, v): every element sees the same operations in the same
    order, so the result is the same to the bit, in 18 array operations instead of 26."""
    n = len(q)
    y = np.concatenate((q, v))
    k1 = np.concatenate((v, acc(q, v, tau)))
    y2 = y + 0.5 * h * k1
    k2 = np.concatenate((y2[n:], acc(y2[:n], y2[n:], tau)))
    y3 = y + 0.5 * h * k2
    k3 = np.concatenate((y3[n:], acc(y3[:n], y3[n:], tau)))
    y4 = y + h * k3
    k4 = np.concatenate((y4[n:], acc(y4[:n], y4[n:], tau)))
    yn = y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return yn[:n], yn[n:]


@INTEGRATORS.register("rk2")
def rk2(acc: Acceleration, integ: Integrate, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
        h: float) -> tuple[np.ndarray, np.ndarray]:
    """Explicit midpoint rule on (q, v): order 2, two dynamics calls per step (half of RK4's).
    Cheaper when the step is short compared with the motion (tools/bench_spider4.py compares
    its error with RK4's)."""
    a1 = acc(q, v, tau)
    vm = v + 0.5 * h * a1
    qm = integ(q, 0.5 * h * v)
    am = acc(qm, vm, tau)
    return integ(q, h * vm), v + h * am


@INTEGRATORS.register("ralston3")
def ralston3(acc: Acceleration, integ: Integrate, q: np.ndarray, v: np.ndarray,
             tau: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Ralston's third-order Runge-Kutta (nodes 0, 1/2, 3/4; weights 2/9, 3/9, 4/9, the
    three-stage scheme of least error bound) on (q, v): order 3, three dynamics calls per step.
    Where RK4's error is far below the need (the SPIDER4's 0.4 ms steps:
    tools/bench_spider4.py), it saves a quarter of the calls."""
    a1 = acc(q, v, tau)
    v2 = v + 0.5 * h * a1
    q2 = integ(q, 0.5 * h * v)
    a2 = acc(q2, v2, tau)
    v3 = v + 0.75 * h * a2
    q3 = integ(q, 0.75 * h * v2)
    a3 = acc(q3, v3, tau)
    qn = integ(q, (h / 9.0) * (2.0 * v + 3.0 * v2 + 4.0 * v3))
    vn = v + (h / 9.0) * (2.0 * a1 + 3.0 * a2 + 4.0 * a3)
    return qn, vn
