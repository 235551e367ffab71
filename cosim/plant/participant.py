"""QuattroPlant: the MuJoCo Quattro as a participant of the co-simulation.

Timing. One do_step is one mj_step. MuJoCo computes positions, sensors and
constraint violations at the *start* of a step, so after mj_step they
describe the previous instant. The plant therefore splits the step:
get_outputs runs mj_step1 (kinematics, sensors) on the current state if it
has not run yet, and the next do_step finishes with mj_step2 (actuation,
constraint solve, integration). That is the same arithmetic as mj_step, so
outputs are exact at the communication point at no extra cost.

Outputs at a communication point t (ports, SI units):

    q[i], qdot[i]        motor angles (eq. 2 convention) and rates
    tau[i]               total drive torque on motor i applied over the step that ended at t
    P.x, P.y, P.z        barycentre of the C_i, C_i = midpoint of the rods' platform ends
    quat.w .. quat.z     platform orientation relative to its initial orientation
    tilt                 rotation angle of that quaternion (rad)
    u[i,j]               (C_i - B_i) / l2 (eq. 10), B_i = midpoint of the rods' arm ends
    residual             largest distance between the two points of the 8 closure constraints
"""
from __future__ import annotations

import math
from functools import partial

import mujoco
import numpy as np

from cosim.errors import PlantError, WiringError
from cosim.kinematics import DEFAULT_GEOMETRY, Geometry, inverse_kinematics
from cosim.master.participant import Participant, Port, ports
from cosim.plant.drive import ReferenceGenerator, static_torques
from cosim.plant.model import N_LEGS, assembled_qpos, build_spec, layout, visual_geom_names
from cosim.plant.params import PlantParams

OUTPUTS: tuple[Port, ...] = (
    ports("q", "rad", N_LEGS, "motor angle q_i (eq. 2)")
    + ports("qdot", "rad/s", N_LEGS, "motor rate")
    + ports("tau", "N m", N_LEGS, "drive torque applied to motor i")
    + tuple(Port(f"P.{c}", "m", "controlled point P, base frame") for c in "xyz")
    + tuple(Port(f"quat.{c}", "", "platform orientation relative to its initial one") for c in "wxyz")
    + (Port("tilt", "rad", "rotation angle of the platform from its initial orientation"),)
    + ports("u", "", (N_LEGS, 3), "leg direction u_i (eq. 10), base frame")
    + (Port("residual", "m", "largest loop-closure constraint violation"),)
)
INPUTS: tuple[Port, ...] = ports("qdot_cmd", "rad/s", N_LEGS, "commanded motor rate")

#: start position (m) when none is given: the middle of the working range, on the axis
DEFAULT_START = (0.0, 0.0, -0.85)

_NAMES = [port.name for port in OUTPUTS]
assert len(_NAMES) == 33          # get_outputs reads the closure gaps from its buffer at 33..56
_I_P, _I_QUAT, _I_TILT = _NAMES.index("P.x"), _NAMES.index("quat.w"), _NAMES.index("tilt")
_I_U, _I_RESIDUAL = _NAMES.index("u[1,1]"), _NAMES.index("residual")

_KIND = {int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule", int(mujoco.mjtGeom.mjGEOM_BOX): "box",
         int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder", int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere"}


class QuattroPlant(Participant):
    """The Adept Quattro with physical parallelograms, stepped by MuJoCo.

    Parameters
    ----------
    start : (x, y, z) m, base frame
        Initial platform position; UnreachablePoseError if out of reach. The
        robot starts there assembled (to rounding) and at rest, the drives in
        equilibrium with gravity.
    params : PlantParams, mapping or None
        Physical and numerical parameters (cosim.plant.params); a mapping
        overrides the defaults, unknown names are an InputError.
    geometry : Geometry
    name : str
    substeps : int
        Physics steps per communication step (default 1). The master exchanges
        values once per communication step; the outputs of every physics step
        stay available to the recorder through :meth:`keep_samples` and
        :meth:`drain_samples`, so the plant is still logged at its physics rate. Running the steps of one
        exchange back to back keeps MuJoCo's data in cache and the Python
        between them to one slice copy (see docs/performance.md).

    Attributes
    ----------
    step_ns : int, the communication step: ``substeps`` physics steps (mj_step each)
    physics_step_ns : int, the physics step (PlantParams.timestep_s)
    model, data : mujoco.MjModel, mujoco.MjData (for inspection; the plant owns them)
    gravity_torque : (4,) N m, the drives' static feed-forward at the start
    params : PlantParams

    Besides the Participant protocol: :meth:`mjcf`, :meth:`body_poses`,
    :meth:`visual_bodies`, :meth:`reset`, :meth:`describe`.
    """

    inputs = INPUTS
    outputs = OUTPUTS
    feedthrough = False

    def __init__(self, start=DEFAULT_START, params=None, geometry: Geometry = DEFAULT_GEOMETRY,
                 name: str = "plant", substeps: int = 1):
        self.name = name
        self.params = PlantParams.coerce(params)
        self.geometry = geometry
        self.start = np.array(start, dtype=float)
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
            raise WiringError(f"{name}: substeps must be a whole number >= 1, got {substeps!r}")
        self.substeps = int(substeps)
        self.physics_step_ns = self.params.step_ns
        self.step_ns = self.physics_step_ns * self.substeps

        # first a model without feed-forward, to weigh the mechanism at the start pose
        spec = build_spec(self.start, self.params, geometry)
        model = spec.compile()
        lay = layout(model)
        self._q0 = inverse_kinematics(self.start, geometry)
        self.gravity_torque = static_torques(
            model, lambda P: assembled_qpos(model, lay, P, geometry), self.start, geometry)
        self._spec = build_spec(self.start, self.params, geometry, gravity_torque=self.gravity_torque)
        # the reference configuration is the assembled start; act = 0 is "hold it"
        self._spec.add_key(name="start", qpos=model.qpos0.tolist(), act=[0.0] * model.na,
                           ctrl=[0.0] * model.nu)
        self.model = self._spec.compile()
        self.data = mujoco.MjData(self.model)
        self._lay = layout(self.model)
        self._output_map = self._build_output_map()
        self._bind()
        self.reset()

    # ------------------------------------------------------------------ set-up
    def _build_output_map(self) -> np.ndarray:
        """Matrix (57, nsensordata): the 33 outputs that are linear in the sensors, then the
        24 closure gaps (rod end minus platform anchor, 8 x (x, y, z)) for the residual."""
        lay, l2 = self._lay, self.geometry.l2
        L = np.zeros((len(OUTPUTS) + 24, self.model.nsensordata))
        eye4 = np.eye(4)
        L[0:4, lay.sens_q] = eye4
        L[4:8, lay.sens_qdot] = eye4
        L[8:12, lay.sens_tau] = eye4
        L[_I_QUAT:_I_QUAT + 4, lay.sens_quat] = eye4
        ends = np.arange(lay.sens_rod_end.start, lay.sens_rod_end.stop).reshape(8, 3)
        B = np.arange(lay.sens_B.start, lay.sens_B.stop).reshape(4, 3)
        for c in range(3):
            L[_I_P + c, ends[:, c]] = 1.0 / 8                  # P = mean of C_i = mean of the 8 rod ends
            for i in range(N_LEGS):
                row = _I_U + 3 * i + c
                L[row, ends[2 * i:2 * i + 2, c]] = 0.5 / l2    # C_i = midpoint of the rod ends
                L[row, B[i, c]] = -1.0 / l2
        gaps = L[len(OUTPUTS):]
        gaps[:, lay.sens_rod_end] = np.eye(24)
        gaps[:, lay.sens_anchor] -= np.eye(24)
        return L

    def reset(self) -> None:
        """Back to the assembled, resting start state (time 0)."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)          # qpos0 is the assembled start; act 0 means "hold q0"
        mujoco.mj_forward(m, d)
        self._ref = ReferenceGenerator(self.start, self._q0, self.geometry)
        self._Pi8[:] = 0.0                 # no command passes before the first resync sets Pi
        self._fresh = True                 # mj_step1 has run on the current state
        self._out_valid = False
        self._t_ns = 0
        self._next_resync_ns = 0
        self._check_warnings("while assembling the start pose")

    def _bind(self) -> None:
        """Views and bound calls for the hot paths (the mjData arrays used never move)."""
        m, d = self.model, self.data
        self._sensordata = d.sensordata
        self._act = d.act
        self._ctrl_view = d.ctrl
        self._step = partial(mujoco.mj_step, m, d)
        self._step1 = partial(mujoco.mj_step1, m, d)
        self._step2 = partial(mujoco.mj_step2, m, d)
        n = len(OUTPUTS)
        self._buf = np.empty(n + 24)
        self._buf_out = self._buf[:n]
        self._act_adr = [int(a) for a in self._lay.act_state]
        # set_inputs writes the 8 controls in one product: integral paths first, then velocity paths
        assert list(self._lay.act_int) == [0, 1, 2, 3] and list(self._lay.act_vel) == [4, 5, 6, 7]
        self._Pi8 = np.zeros((8, 4))
        self._resync_ns = int(round(self.params.drive_resync_s * 1e9))
        self._last_out = np.empty(len(OUTPUTS))
        self._out_valid = False
        # the sample log for the recorder (off unless keep_samples() turns it on)
        self._keep = False
        self._log_sens = np.empty((1024, self.model.nsensordata))
        self._log_t = np.empty(1024, dtype=np.int64)
        self._log_out = np.empty((1024, len(OUTPUTS)))
        self._log_done = np.zeros(1024, dtype=bool)
        self._log_n = 0
        self._native = None                                # the kernel's state while it runs the plant
        self._warnings = d.warning.number                  # a live view of the counters
        self._no_warnings = np.zeros_like(self._warnings).tobytes()

    # ---------------------------------------------------------- the protocol
    def initialize(self, start_ns: int) -> None:
        self._t_ns = int(start_ns)
        self._next_resync_ns = int(start_ns)

    def set_inputs(self, values) -> None:
        if self._t_ns >= self._next_resync_ns:
            self._resync()
        # one product for both paths of the four drives (integral first, then velocity);
        # a NaN or inf command poisons every control, and MuJoCo flags it at the next step
        np.dot(self._Pi8, values, out=self._ctrl_view)

    def _resync(self) -> None:
        a = self._act
        now = a.tolist()       # Python floats: numpy scalars would make the scalar code 3x slower
        act, Pi = self._ref.resync([now[adr] for adr in self._act_adr])
        for adr, value in zip(self._act_adr, act):
            a[adr] = value
        self._Pi8[:] = Pi + Pi
        self._next_resync_ns = self._t_ns + self._resync_ns

    def get_outputs(self, out: np.ndarray) -> None:
        if not self._fresh:
            self._step1()
            self._fresh = True
        if not self._out_valid:
            self._outputs_from(self._sensordata, self._last_out)
            self._out_valid = True
            if self._keep and self._log_n and not self._log_done[self._log_n - 1]:
                # the last kept step is this state: log exactly what the exchange sees
                self._log_out[self._log_n - 1] = self._last_out
                self._log_done[self._log_n - 1] = True
        out[:] = self._last_out

    def _outputs_from(self, sensors: np.ndarray, out: np.ndarray) -> None:
        """The 33 outputs from one row of sensordata (a matrix product and scalar math).

        Scalar Python for the two nonlinear outputs: on 4- and 24-element arrays one
        numpy call costs more than the arithmetic.
        """
        buf = self._buf
        np.dot(self._output_map, sensors, out=buf)
        v = buf.tolist()
        w, x, y, z = v[_I_QUAT:_I_QUAT + 4]
        buf[_I_TILT] = 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w))
        # largest |rod end - platform anchor| of the 8 closures, v[33:57] (unrolled)
        buf[_I_RESIDUAL] = math.sqrt(max(
            v[33] * v[33] + v[34] * v[34] + v[35] * v[35], v[36] * v[36] + v[37] * v[37] + v[38] * v[38],
            v[39] * v[39] + v[40] * v[40] + v[41] * v[41], v[42] * v[42] + v[43] * v[43] + v[44] * v[44],
            v[45] * v[45] + v[46] * v[46] + v[47] * v[47], v[48] * v[48] + v[49] * v[49] + v[50] * v[50],
            v[51] * v[51] + v[52] * v[52] + v[53] * v[53], v[54] * v[54] + v[55] * v[55] + v[56] * v[56]))
        out[:] = self._buf_out

    def do_step(self, t_ns: int, dt_ns: int) -> None:
        if dt_ns != self.step_ns:
            raise WiringError(f"{self.name} steps by {self.substeps} x {self.physics_step_ns} ns = "
                              f"{self.step_ns} ns, asked for {dt_ns} ns")
        # mj_step2 then mj_step1 is mj_step's arithmetic with the positions and sensors of the
        # new state computed at once, so every physics step leaves its outputs in sensordata
        step1, step2 = self._step1, self._step2
        if not self._fresh:
            step1()
        if self._keep:
            h = self.physics_step_ns
            if self._log_n + self.substeps > len(self._log_t):
                self._grow_log()
            sens, times, n = self._log_sens, self._log_t, self._log_n
            self._log_done[n:n + self.substeps] = False
            for k in range(1, self.substeps + 1):
                step2()
                step1()
                sens[n] = self._sensordata
                times[n] = t_ns + k * h
                n += 1
            self._log_n = n
        else:
            for _ in range(self.substeps):
                step2()
                step1()
        self._fresh = True
        self._out_valid = False
        self._t_ns = t_ns + dt_ns
        # any MuJoCo warning (bad qpos/qvel/qacc/ctrl: NaN or > 1e10) bumps a counter
        if self._warnings.tobytes() != self._no_warnings:
            self._check_warnings(f"in the step from t = {t_ns * 1e-9:.6f} s")

    def compiled(self):
        """The plant for the compiled engine (cosim.master.compiled).

        The kernel calls mj_step2/mj_step1 of the MuJoCo library this process
        loaded, on the same mjModel/mjData, and does what :meth:`get_outputs`,
        :meth:`set_inputs` and :meth:`do_step` do with the same maps (the
        output map of the sensors, the command projection) and the reference
        re-sync every ``drive_resync_s`` (ReferenceGenerator.resync, the same
        operations in C). Python keeps the growth of the sample log. None when
        libmujoco cannot be found.
        """
        from cosim.master.compiled import MAX_SEGMENT, CompiledForm
        from cosim.native import structs as S
        functions = _mujoco_functions()
        if functions is None:
            return None
        m, d = self.model, self.data
        warnings = self._warnings
        # the output map's nonzeros by rows (most of the 57 x nsensordata entries are zero)
        rows, cols = np.nonzero(self._output_map)
        map_start = np.searchsorted(rows, np.arange(len(self._output_map) + 1)).astype(np.int64)
        cols = cols.astype(np.int64)
        vals = np.ascontiguousarray(self._output_map[rows, cols])
        st = S.Mujoco(m=m._address, d=d._address, step1=functions[0], step2=functions[1],
                      sensordata=S.dptr(self._sensordata), nsens=m.nsensordata, ctrl=S.dptr(self._ctrl_view),
                      nctrl=m.nu, in_map=S.dptr(self._Pi8), n_in=len(INPUTS), map_start=S.i64ptr(map_start),
                      map_col=S.i64ptr(cols), map_val=S.dptr(vals),
                      n_rows=len(self._buf), n_out=len(OUTPUTS), i_quat=_I_QUAT, i_angle=_I_TILT, i_gap=_I_RESIDUAL,
                      n_gaps=8, work=S.dptr(self._buf), warnings=warnings.__array_interface__["data"][0],
                      n_warnings=len(warnings), warning_stride=warnings.strides[0] // warnings.itemsize,
                      substeps=self.substeps, physics_step_ns=self.physics_step_ns, fresh=int(self._fresh),
                      out_valid=int(self._out_valid), keep=int(self._keep), last_out=S.dptr(self._last_out))
        assert m.nu == self._Pi8.shape[0] and warnings.dtype == np.int32

        def bind_log():
            st.log_out, st.log_t = S.dptr(self._log_out), S.i64ptr(self._log_t)
            st.log_done = self._log_done.ctypes.data
            st.log_cap = len(self._log_t)
        bind_log()
        st.log_n = self._log_n
        st.t_ns = self._t_ns
        # the re-sync runs in the kernel, from the reference's state now
        ref = self._ref.constants()
        P, act, Jp = self._ref.state()
        st.resync_ns, st.next_resync_ns = self._resync_ns, self._next_resync_ns
        st.act, st.pi8 = S.dptr(self._act), S.dptr(self._Pi8)
        st.act_adr[:] = self._act_adr
        st.legs[:] = [v for pair in ref["legs"] for v in pair]
        st.q0[:] = list(ref["q0"])
        st.dr, st.l1, st.l2, st.kk = ref["dr"], ref["l1"], ref["l2"], ref["k"]
        st.ref_P[:], st.ref_act[:] = list(P), list(act)
        st.ref_Jp[:] = [v for row in Jp for v in row]

        def start():        # from here the kernel holds the sample log's count
            self._native = st

        def prepare(t_ns):
            if st.keep:    # room for the longest segment's physics steps
                need = int(st.log_n) + MAX_SEGMENT * self.substeps + 1
                if need > st.log_cap:
                    self._log_n = int(st.log_n)
                    while len(self._log_t) < need:
                        self._grow_log()
                    bind_log()

        def error(code, t_ns):
            if code == S.E_REACH:
                x, y, z = st.ref_P
                return PlantError(f"the drive reference left the workspace at P_ref = ({x:.4f}, {y:.4f}, "
                                  f"{z:.4f}) m: the velocity command drove it out of reach")
            if code == S.E_WARNING:
                try:
                    self._check_warnings(f"in the step from t = {t_ns * 1e-9:.6f} s")
                except PlantError as exc:
                    return exc
            return PlantError(f"{self.name}: the compiled engine reported {S.ERRORS.get(code, code)} "
                              f"at t = {t_ns * 1e-9:.6f} s")

        def finish():
            self._fresh, self._out_valid = bool(st.fresh), bool(st.out_valid)
            self._t_ns, self._log_n = int(st.t_ns), int(st.log_n)
            self._next_resync_ns = int(st.next_resync_ns)
            self._ref.restore(st.ref_P, st.ref_act, [st.ref_Jp[4 * r:4 * r + 4] for r in range(3)])
            self._native = None
        return CompiledForm(S.K_MUJOCO, st, prepare=prepare, error=error, start=start,
                            finish=finish, keep=(map_start, cols, vals))

    def keep_samples(self, on: bool = True) -> None:
        """Keep the sensors of every physics step for :meth:`drain_samples` (the recorder asks).

        Starts with the current state, so a log includes the initial instant.
        """
        self._keep = bool(on)
        self._log_n = 0
        if on:
            if not self._fresh:
                self._step1()
                self._fresh = True
            self._log_append(self._t_ns)

    def _grow_log(self) -> None:
        # the recorder drains every batch, so this only happens with long batches
        self._log_sens = np.concatenate([self._log_sens, np.empty_like(self._log_sens)])
        self._log_t = np.concatenate([self._log_t, np.empty_like(self._log_t)])
        self._log_out = np.concatenate([self._log_out, np.empty_like(self._log_out)])
        self._log_done = np.concatenate([self._log_done, np.zeros_like(self._log_done)])

    def _log_append(self, t_ns: int) -> None:
        n = self._log_n
        if n == len(self._log_t):
            self._grow_log()
        self._log_sens[n] = self._sensordata
        self._log_t[n] = t_ns
        self._log_done[n] = False
        self._log_n = n + 1

    def drain_samples(self) -> tuple[np.ndarray, np.ndarray]:
        """Outputs of every physics step kept since the last drain.

        Returns (t_ns (n,), rows (n, n_outputs)), new arrays, in time order. Each
        row is computed by the same routine as :meth:`get_outputs` (the rows of
        exchange instants are the very values the exchange saw), so a log holds
        exactly what the plant output, whatever the recorder's batch size.
        """
        native = self._native
        n = self._log_n if native is None else int(native.log_n)
        self._log_n = 0
        if native is not None:
            native.log_n = 0
        out, done, sens = self._log_out, self._log_done, self._log_sens
        for k in range(n):
            if not done[k]:
                self._outputs_from(sens[k], out[k])
        done[:n] = False
        return self._log_t[:n].copy(), out[:n].copy()

    # ------------------------------------------------------------- checks
    def _check_warnings(self, when: str) -> None:
        """Raise PlantError naming every MuJoCo warning counted so far (one line)."""
        counts = self.data.warning.number.tolist()
        bad = [(i, n) for i, n in enumerate(counts) if n > 0]
        if not bad:
            return
        what = []
        for i, n in bad:
            label = _WARNINGS.get(i, f"warning {i}")
            if i in _DOF_WARNINGS:
                label += f" at {self._dof_name(int(self.data.warning[i].lastinfo))}"
            what.append(label + ("" if n == 1 else f" ({n} times)"))
        if [i for i, _ in bad] == [int(mujoco.mjtWarning.mjWARN_BADCTRL)]:
            advice = "the command qdot_cmd was NaN, inf or beyond 1e10 rad/s"
        else:
            advice = (f"the simulation is unstable (try a smaller timestep_s than {self.params.timestep_s} s, "
                      "or softer drive gains)")
        raise PlantError(f"{self.name}: MuJoCo reported {'; '.join(what)} {when}: {advice}")

    def _dof_name(self, dof: int) -> str:
        m = self.model
        if not 0 <= dof < m.nv:
            return f"dof {dof}"
        return f"dof {dof} (joint {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, int(m.dof_jntid[dof]))})"

    # ------------------------------------------------------------- extras
    def mjcf(self) -> str:
        """The model as MJCF XML, assembled at the start pose, with the keyframe "start"."""
        return self._spec.to_xml()

    def visual_bodies(self) -> list[dict]:
        """What the recorder draws, in the order of :meth:`body_poses`.

        Each item: ``name``; ``kind`` ("capsule", "box", "cylinder", "sphere");
        ``size``, full extents (m) along the shape's local x, y, z (a capsule's
        or a cylinder's axis is z, its length includes a capsule's end caps);
        ``rgba``.
        """
        m = self.model
        items = []
        for name, gid in zip(visual_geom_names(), self._lay.visual_geoms):
            kind = _KIND[int(m.geom_type[gid])]
            s = m.geom_size[gid]
            if kind == "capsule":
                size = (2 * s[0], 2 * s[0], 2 * (s[1] + s[0]))
            elif kind == "cylinder":
                size = (2 * s[0], 2 * s[0], 2 * s[1])
            elif kind == "sphere":
                size = (2 * s[0],) * 3
            else:
                size = tuple(2 * s)
            items.append({"name": name, "kind": kind, "size": tuple(float(v) for v in size),
                          "rgba": tuple(round(float(v), 4) for v in m.geom_rgba[gid])})
        return items

    def body_poses(self) -> np.ndarray:
        """Poses of the visual bodies now, shape (n, 7): x, y, z (m), qw, qx, qy, qz; base frame.

        Centre and orientation of each shape of :meth:`visual_bodies`; a new
        read-only array.
        """
        if not self._fresh:
            self._step1()
            self._fresh = True
        d = self.data
        ids = self._lay.visual_geoms
        out = np.empty((len(ids), 7))
        out[:, :3] = d.geom_xpos[ids]
        mats = d.geom_xmat[ids]
        for k in range(len(ids)):
            mujoco.mju_mat2Quat(out[k, 3:], mats[k])
        out.setflags(write=False)
        return out

    def describe(self) -> dict:
        out = {"plant.start_m": " ".join(f"{v:.6g}" for v in self.start),
               "plant.mujoco": mujoco.__version__,
               "plant.gravity_torque_Nm": " ".join(f"{v:.6g}" for v in self.gravity_torque)}
        out.update({f"plant.{k}": str(v) for k, v in self.params.as_dict().items()})
        out.update({f"geometry.{k}": str(v) for k, v in self.geometry.as_dict().items()})
        return out


def _mujoco_functions():
    """Addresses of mj_step1 and mj_step2 in the MuJoCo library this process loaded, or None."""
    global _MJ_FUNCTIONS
    if _MJ_FUNCTIONS is None:
        import ctypes
        from pathlib import Path
        found = ()
        here = Path(mujoco.__file__).parent
        for lib in sorted(here.glob("*mujoco*")):
            if lib.suffix in (".so", ".dylib", ".dll") or ".so." in lib.name:
                if lib.name.startswith("_"):
                    continue
                try:
                    handle = ctypes.CDLL(str(lib))
                    found = tuple(ctypes.cast(getattr(handle, f), ctypes.c_void_p).value
                                  for f in ("mj_step1", "mj_step2"))
                    break
                except (OSError, AttributeError):
                    continue
        _MJ_FUNCTIONS = found
    return _MJ_FUNCTIONS or None


_MJ_FUNCTIONS = None

_WARNINGS = {int(mujoco.mjtWarning.mjWARN_INERTIA): "an inertia matrix that is not positive definite",
             int(mujoco.mjtWarning.mjWARN_CONTACTFULL): "a full contact buffer",
             int(mujoco.mjtWarning.mjWARN_CNSTRFULL): "a full constraint buffer",
             int(mujoco.mjtWarning.mjWARN_BADQPOS): "a bad position (NaN or > 1e10)",
             int(mujoco.mjtWarning.mjWARN_BADQVEL): "a bad velocity (NaN or > 1e10)",
             int(mujoco.mjtWarning.mjWARN_BADQACC): "a bad acceleration (NaN or > 1e10)",
             int(mujoco.mjtWarning.mjWARN_BADCTRL): "a bad control (NaN or > 1e10)"}
_DOF_WARNINGS = {int(mujoco.mjtWarning.mjWARN_BADQPOS), int(mujoco.mjtWarning.mjWARN_BADQVEL),
                 int(mujoco.mjtWarning.mjWARN_BADQACC)}
