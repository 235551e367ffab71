"""A model of the sampled visual-servo loop, to predict what sample period and latency do.

Linearisation. Near the goal, e = N^T (P - P_goal) to first order and the
control law commands tau_p = -lambda N^T+ E, so in the coordinates
z = N^T+ E (a Cartesian displacement in the range of N^T) every direction of
the error obeys the same scalar loop, decoupled from the others: in
continuous time with ideal drives z' = -lambda z, a decay at rate lambda.

What the co-simulation adds to that, and the model with it:

* sampling at period T with a zero-order hold on the command (the FMU);
* a computation delay L, 0 <= L < T: the command computed at t_k acts from
  t_k + L (the FMU's latency);
* the drives: the platform velocity v follows the commanded velocity c
  through the velocity servo, modelled as a first-order lag of time constant
  tau_s measured on the plant (cosim.models.servo.SERVO_TIME_CONSTANT_S):
  tau_s v' = c - v, and z' = v.

The plant G(s) = 1 / (s (tau_s s + 1)) is discretised exactly over the two
parts of each period with python-control's zero-order-hold ``c2d``: over
[t_k, t_k + L) the previous command c_{k-1} acts, over [t_k + L, t_k+1) the new
one c_k = -lambda z_k. With x = (z, v) and the held command as a third
state, the closed loop is x_{k+1} = Phi_R (Phi_L x_k + Gam_L c_{k-1}) + Gam_R c_k,
a 3-state discrete system whose spectral radius decides stability, whose
dominant pole gives the damping, and whose response from a unit initial
error gives the settling time (to 2 % by default) and the overshoot.

Limits of the model: it is linear (large steps at long periods move the
platform far in one sample, where N^T changes), it ignores the constraint
dynamics of the plant and the coupling between error directions that the
servo lag introduces when the drives differ, and a noisy measurement only
adds a forced response. Sweep tests compare it with co-simulation.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from cosim import ranges
from cosim.errors import InputError

#: most samples of the simulated response; a longer horizon is sampled every m-th period (see predict)
MAX_RESPONSE_SAMPLES = 200_000


@dataclass(frozen=True)
class Prediction:
    """Prediction for one (lambda, period, latency, servo) point. SI units."""

    lam: float
    period_s: float
    latency_s: float
    servo_time_constant_s: float
    stable: bool
    spectral_radius: float
    poles: list                 # closed-loop poles in z, as [re, im] pairs
    damping_ratio: float        # of the dominant pole (1 for a real positive pole)
    settling_time_s: float      # to within `band` of a unit initial error; inf if unstable
    overshoot: float            # largest excursion past zero, as a fraction of the initial error
    band: float

    def as_json(self) -> dict:
        return asdict(self)


def check_loop(lam: float, period_s: float, latency_s: float, servo_time_constant_s: float):
    """The loop's parameters as floats, each inside its range (cosim.ranges), else an InputError.

    lambda 0.001 to 10000 1/s, period 1e-6 to 10 s, latency from 0 up to (not
    including) the period, servo time constant 0 (ideal drives) or 1e-6 to 10 s.
    """
    lam = ranges.GAIN.check(lam)
    period_s = ranges.PERIOD.check(period_s)
    latency_s = ranges.latency(latency_s, period_s)
    if servo_time_constant_s != 0:
        try:
            servo_time_constant_s = ranges.SERVO_TIME_CONSTANT.check(servo_time_constant_s)
        except InputError as exc:
            raise InputError(f"{exc} (or 0 for ideal drives)") from None
    servo_time_constant_s = float(servo_time_constant_s)
    return lam, period_s, latency_s, servo_time_constant_s


def closed_loop(lam: float, period_s: float, latency_s: float = 0.0, servo_time_constant_s: float = 0.0):
    """The discrete closed loop of one error direction as a python-control StateSpace.

    States (z, v, c_prev): error coordinate (m), platform velocity (m/s), held
    command (m/s); without a servo lag (z, c_prev). Output z. Sample time ``period_s``.
    Parameters out of their ranges (:func:`check_loop`) are an InputError.
    """
    import control
    lam, period_s, latency_s, servo_time_constant_s = check_loop(lam, period_s, latency_s, servo_time_constant_s)
    tau = servo_time_constant_s
    if tau > 0:
        plant = control.ss([[0.0, 1.0], [0.0, -1.0 / tau]], [[0.0], [1.0 / tau]], [[1.0, 0.0]], [[0.0]])
    else:   # ideal drives, v = c: the plant is the integrator z' = c
        plant = control.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]])
    n = plant.nstates

    def hold(duration):
        if duration <= 0:
            return np.eye(n), np.zeros((n, 1))
        d = control.c2d(plant, duration, method="zoh")
        return np.asarray(d.A), np.asarray(d.B)

    Phi_L, Gam_L = hold(latency_s)
    Phi_R, Gam_R = hold(period_s - latency_s)
    K = np.zeros((1, n))
    K[0, 0] = -lam                               # c_k = -lambda z_k
    A = np.zeros((n + 1, n + 1))
    A[:n, :n] = Phi_R @ Phi_L + Gam_R @ K
    A[:n, n:] = Phi_R @ Gam_L
    A[n:, :n] = K                                # the new command becomes the held one
    C = np.zeros((1, n + 1))
    C[0, 0] = 1.0
    return control.ss(A, np.zeros((n + 1, 1)), C, [[0.0]], period_s)


def predict(lam: float, period_s: float, latency_s: float = 0.0, servo_time_constant_s: float | None = None,
            band: float = 0.02, horizon_s: float | None = None) -> Prediction:
    """Stability, damping and settling of the sampled loop.

    Parameters
    ----------
    lam : float
        Gain lambda (1/s), 0.001 to 10000.
    period_s, latency_s : float
        Sample period (1e-6 to 10 s) and computation delay (0 <= latency < period).
    servo_time_constant_s : float, optional
        Velocity-servo time constant (0 to 10 s); default the plant's measured one.
    band : float
        Settling band, a fraction of the initial error strictly between 0 and
        1 (default 2 %).
    horizon_s : float, optional
        How long to simulate the response for the settling time
        (default 40 / lambda or 400 periods, whichever is longer). When that
        is more than MAX_RESPONSE_SAMPLES periods (a slow loop sampled fast),
        the response is taken every m-th period, so the settling time is
        rounded up to m periods, a small fraction of it.

    Values out of range are an InputError naming the value and the range.
    """
    import control
    if servo_time_constant_s is None:
        servo_time_constant_s = default_servo_time_constant()
    lam, period_s, latency_s, servo_time_constant_s = check_loop(lam, period_s, latency_s, servo_time_constant_s)
    band = ranges.BAND.check(band)
    if horizon_s is not None:
        horizon_s = ranges.PREDICTION_HORIZON.check(horizon_s)
    sys_d = closed_loop(lam, period_s, latency_s, servo_time_constant_s)
    poles = np.asarray(control.poles(sys_d))
    radius = float(np.max(np.abs(poles)))
    stable = radius < 1.0
    dominant = poles[np.argmax(np.abs(poles))]
    if abs(dominant) > 0 and not (dominant.imag == 0 and dominant.real > 0):
        s = np.log(dominant) / period_s           # the continuous pole it corresponds to
        zeta = float(-s.real / abs(s)) if abs(s) > 0 else 1.0
    else:
        zeta = 1.0
    settling, overshoot = np.inf, np.inf
    if stable:
        horizon = horizon_s or max(40.0 / lam, 400 * period_s)
        steps = int(np.ceil(horizon / period_s))
        stride = max(1, -(-steps // MAX_RESPONSE_SAMPLES))
        sampled = sys_d
        if stride > 1:       # the same loop observed every stride-th period
            sampled = control.ss(np.linalg.matrix_power(np.asarray(sys_d.A), stride), sys_d.B, sys_d.C, sys_d.D,
                                 stride * period_s)
        n = -(-steps // stride) + 1
        t = np.arange(n) * (stride * period_s)
        x0 = np.zeros(sys_d.nstates)
        x0[0] = 1.0
        response = control.initial_response(sampled, t, initial_state=x0)
        z = np.asarray(response.outputs).reshape(-1)
        outside = np.flatnonzero(np.abs(z) > band)
        settling = float(t[outside[-1] + 1]) if len(outside) and outside[-1] + 1 < n else (
            0.0 if not len(outside) else np.inf)
        overshoot = float(max(0.0, -np.min(z)))
    return Prediction(lam=lam, period_s=period_s, latency_s=latency_s, servo_time_constant_s=servo_time_constant_s,
                      stable=stable, spectral_radius=radius, poles=[[float(p.real), float(p.imag)] for p in poles],
                      damping_ratio=zeta, settling_time_s=settling, overshoot=overshoot, band=band)


def spectral_radius(lam: float, period_s: float, latency_s: float = 0.0,
                    servo_time_constant_s: float | None = None) -> float:
    """Largest |pole| of the closed loop (< 1: stable); cheaper than predict()."""
    if servo_time_constant_s is None:
        servo_time_constant_s = default_servo_time_constant()
    return float(np.max(np.abs(np.linalg.eigvals(closed_loop(lam, period_s, latency_s, servo_time_constant_s).A))))


def stability_limit(lam: float, latency_fraction: float = 0.0, servo_time_constant_s: float | None = None,
                    high_s: float = ranges.PERIOD.high) -> float:
    """Largest period (s) the loop is stable at, by bisection, with latency = fraction x period.

    Searched within 1e-6 s to ``high_s`` (at most 10 s, the top of cosim.ranges.PERIOD);
    returns ``high_s`` when the loop is stable there too, 0 when unstable at 1e-6 s.
    """
    if servo_time_constant_s is None:
        servo_time_constant_s = default_servo_time_constant()
    lam = ranges.GAIN.check(lam)
    latency_fraction = ranges.LATENCY_FRACTION.check(latency_fraction)
    high_s = min(float(high_s), ranges.PERIOD.high)

    def stable(T):
        return spectral_radius(lam, T, latency_fraction * T, servo_time_constant_s) < 1.0
    low, high = 1e-6, high_s
    if not stable(low):
        return 0.0
    if stable(high):
        return high
    for _ in range(60):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if stable(mid) else (low, mid)
    return low


def default_servo_time_constant() -> float:
    """The plant's measured velocity-servo time constant (s)."""
    from cosim.models.servo import SERVO_TIME_CONSTANT_S
    return float(SERVO_TIME_CONSTANT_S)
