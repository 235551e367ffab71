"""Small participants with known discrete-time behaviour, for testing the master."""

from cosim.errors import RunError
from cosim.master import Participant, Port


class Integrator(Participant):
    """x(t + h) = x(t) + h u(t): a plant whose outputs do not depend on inputs at t."""

    def __init__(self, name="plant", step_ns=1_000_000, x0=1.0):
        self.name, self.step_ns, self.x0 = name, step_ns, x0
        self.inputs = (Port("u", "m/s"),)
        self.outputs = (Port("x", "m"),)
        self.seen = []

    def initialize(self, start_ns):
        self.x, self.u = self.x0, 0.0

    def set_inputs(self, values):
        self.u = float(values[0])

    def get_outputs(self, out):
        out[0] = self.x

    def do_step(self, t_ns, dt_ns):
        self.seen.append((t_ns, self.u))
        self.x += dt_ns * 1e-9 * self.u


class Gain(Participant):
    """y = -k u at the same instant (direct feedthrough)."""

    feedthrough = True

    def __init__(self, name="controller", step_ns=1_000_000, k=5.0, fail_at_ns=None):
        self.name, self.step_ns, self.k, self.fail_at_ns = name, step_ns, k, fail_at_ns
        self.inputs = (Port("x", "m"),)
        self.outputs = (Port("u", "m/s"),)

    def set_inputs(self, values):
        self.x = float(values[0])

    def get_outputs(self, out):
        out[0] = -self.k * self.x

    def do_step(self, t_ns, dt_ns):
        if self.fail_at_ns is not None and t_ns >= self.fail_at_ns:
            raise RunError(f"{self.name} failed on purpose at {t_ns} ns")
