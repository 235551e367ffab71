"""The measurement model: unit directions as a camera would report them.

A camera reconstructs each leg's direction from the image of its rods; it
reports a unit vector, off the true direction by its error. The model takes
the plant's directions (eq. 10: (C_i - B_i) / l2, whose norm differs from 1 by
the loop-closure residual), normalises them, and perturbs them by an angular
error of one of three kinds:

``none``      no error;
``white``     a new error at every sample, independent between samples and legs;
``constant``  one fixed rotation per leg for the whole run (a calibration error).

The error angle is drawn uniformly over the spherical cap of half-angle
``angle_rad`` about the true direction (cos of the angle uniform on
[cos angle_rad, 1], azimuth uniform): every reported direction lies inside the
cone that eq. (21) assumes. For ``constant`` the rotation axis is uniform on
the sphere and the rotation angle drawn the same way, so the deviation is at
most ``angle_rad`` whatever the direction. Random numbers come from one
seeded generator, drawn in fixed blocks, so a seed gives the same errors
whatever the run length.
"""
from __future__ import annotations

import math

import numpy as np

from cosim.errors import InputError
from cosim.master.participant import Participant, ports

NOISE_KINDS = ("none", "white", "constant")
_BLOCK = 1024


class DirectionMeasurement(Participant):
    """Normalise and perturb ``n`` unit directions; inputs and outputs ``u[i,j]``.

    Parameters
    ----------
    step_ns : int
        Sample period (ns), normally the controller's.
    kind : str
        One of NOISE_KINDS.
    angle_rad : float
        Half-angle of the error cone (rad).
    seed : int
    n : int
        Number of directions (legs).
    """

    feedthrough = True

    def __init__(self, step_ns: int, kind: str = "none", angle_rad: float = 0.0, seed: int = 0, n: int = 4,
                 name: str = "measurement"):
        if kind not in NOISE_KINDS:
            raise InputError(f"noise kind {kind!r} is not one of {', '.join(NOISE_KINDS)}")
        if not (np.isfinite(angle_rad) and 0.0 <= angle_rad < np.pi / 2):
            raise InputError(f"noise angle must be in [0, 90) degrees, got {np.degrees(angle_rad)!r}")
        self.name = name
        self.step_ns = int(step_ns)
        self.kind = kind if angle_rad > 0 else "none"
        self.angle_rad = float(angle_rad)
        self.seed = int(seed)
        self.n = n
        self.inputs = ports("u", "1", (n, 3), "true leg direction from the plant, eq. 10")
        self.outputs = ports("u", "1", (n, 3), "measured unit leg direction")
        self._u = np.zeros((n, 3))
        self._out = np.zeros((n, 3))
        self._flat = self._out.reshape(-1)      # a view: what get_outputs copies

    def initialize(self, start_ns: int) -> None:
        self._rng = np.random.default_rng(self.seed)
        self._k = 0
        self._block = None
        if self.kind == "constant":
            axis = self._rng.normal(size=(self.n, 3))
            axis /= np.linalg.norm(axis, axis=1, keepdims=True)
            angle = np.arccos(self._cap_cos(self.n))
            self._rotations = np.stack([_rotation(a, t) for a, t in zip(axis, angle)])

    def _cap_cos(self, size) -> np.ndarray:
        return 1.0 - self._rng.random(size) * (1.0 - np.cos(self.angle_rad))

    def _new_block(self) -> np.ndarray:
        """(_BLOCK, n, 3): cos, sin*cos(az), sin*sin(az) of the errors of the next _BLOCK samples."""
        c = self._cap_cos((_BLOCK, self.n))
        s = np.sqrt(1.0 - c * c)
        az = self._rng.random((_BLOCK, self.n)) * 2 * np.pi
        return np.stack([c, s * np.cos(az), s * np.sin(az)], axis=-1)

    def _next_white(self) -> np.ndarray:
        """(n, 3): the next sample's errors."""
        if self._block is None or self._k % _BLOCK == 0:
            self._block = self._new_block()
        row = self._block[self._k % _BLOCK]
        self._k += 1
        return row

    def set_inputs(self, values: np.ndarray) -> None:
        if self.kind == "none":
            # the common case, at every sample: scalar arithmetic on 12 numbers beats numpy's
            # per-call cost (measured 3.9 us against 9.4 us for the vectorised form)
            v = values.tolist()
            out = []
            for i in range(0, 3 * self.n, 3):
                x, y, z = v[i], v[i + 1], v[i + 2]
                r = 1.0 / math.sqrt(x * x + y * y + z * z)
                out += (x * r, y * r, z * r)
            self._flat[:] = out
            return
        u = self._u
        u[:] = values.reshape(self.n, 3)
        u /= np.sqrt(np.einsum("ij,ij->i", u, u))[:, None]
        if self.kind == "none":
            self._out[:] = u
        elif self.kind == "constant":
            np.einsum("nij,nj->ni", self._rotations, u, out=self._out)
        else:
            w = self._next_white()
            # an orthonormal basis (a, b) of the plane normal to each u
            ref = np.where(np.abs(u[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
            a = np.cross(u, ref)
            a /= np.sqrt(np.einsum("ij,ij->i", a, a))[:, None]
            b = np.cross(u, a)
            self._out[:] = w[:, 0:1] * u + w[:, 1:2] * a + w[:, 2:3] * b

    def get_outputs(self, out: np.ndarray) -> None:
        out[:] = self._flat

    def do_step(self, t_ns: int, dt_ns: int) -> None:
        pass

    def compiled(self):
        """The model for the compiled engine (cosim.master.compiled); same arithmetic, same draws.

        White errors are drawn by the same generator in the same blocks, two
        blocks ahead in a window the kernel reads; ``prepare`` slides it before
        each segment (segments are far shorter than a block). A run on the
        compiled engine leaves the generator one block ahead: ``initialize``
        starts the next run afresh anyway.
        """
        from cosim.master.compiled import CompiledForm
        from cosim.native import structs as S
        kind = {"none": 0, "constant": 1, "white": 2}[self.kind]      # kernel.c's codes
        st = S.Directions(n=self.n, kind=kind, out=S.dptr(self._out), k=self._k, base=0, cap=0)
        keep = []
        prepare = start = None
        if self.kind == "constant":
            rot = np.ascontiguousarray(self._rotations)
            st.rot = S.dptr(rot)
            keep.append(rot)
        elif self.kind == "white":
            if self._k % _BLOCK:      # mid-block (only if sampled before): start from a fresh Python state
                return None
            window = np.empty((2 * _BLOCK, self.n, 3))
            st.white, st.base, st.cap = S.dptr(window), self._k, 2 * _BLOCK
            keep.append(window)

            def start():       # the draws, once the kernel runs (a refused engine draws nothing)
                window[:_BLOCK] = self._new_block()
                window[_BLOCK:] = self._new_block()

            def prepare(t_ns):
                if st.k - st.base >= _BLOCK:
                    window[:_BLOCK] = window[_BLOCK:]
                    window[_BLOCK:] = self._new_block()
                    st.base += _BLOCK

        def finish():
            self._k = int(st.k)
            if kind == 2 and st.k % _BLOCK:
                first = (st.k // _BLOCK) * _BLOCK - st.base     # the current block's row in the window
                self._block = keep[0][first:first + _BLOCK].copy()
        return CompiledForm(S.K_DIRECTIONS, st, prepare=prepare, start=start, finish=finish, keep=tuple(keep))

    def describe(self) -> dict:
        return {"noise.kind": self.kind, "noise.angle_rad": repr(self.angle_rad), "noise.seed": str(self.seed)}


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix about a unit axis (Rodrigues)."""
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * (K @ K)
