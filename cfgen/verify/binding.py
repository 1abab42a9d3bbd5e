"""Python binding of a generated folder: compile it with the system C compiler, load it with ctypes.

    ctrl = CController("generated/paper")
    u = ctrl.output(state, x, y_r); ds = ctrl.derivative(state, x, y_r)
    u, next_state = ctrl.step(state, x, y_r); dx = ctrl.plant(x, u)
    state = ctrl.init_at(x, y_r)                     # NAME_init_at: the start consistent with x

States are flat NumPy vectors in the layout of the generated header (the spec's
design's `StateLayout`: 4n+1 reals for the paper's). `step` runs the real `NAME_step`
on one persistent `NAME_state`, so anything the struct keeps beyond those reals
(`u_last`, the safe u of the "hold" guard) carries over from call to call, as on a target.
`status` is the return value of the last call (`STATUS` names the codes: 0 good, 1 saturated, 2, 4, 8, 16 refused).
With [design] reference = "exact" the reference argument `y_r` is r = (y_r, y_r') (NAME_NR = 2 reals).
"""

from __future__ import annotations

import ctypes
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from cfgen.core.status import ERR_MASK, STATUS
from cfgen.core.templating import environment
from cfgen.core.toolchain import ToolError, ToolMissing, compile_shared
from cfgen.plan import plan
from cfgen.plan.layout import StateLayout
from cfgen.spec.folder import load_spec
from cfgen.spec.schema import Spec

CFLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-shared"]


class CompileError(ToolError):
    """The folder's C did not compile with the host compiler."""


def compile_library(folder: Path, spec: Spec, workdir: Path, extra_flags: Sequence[str] = (),
                    layout: StateLayout | None = None) -> Path:
    """Compile the folder's controller, its simulation functions (NAME_sim.c: NAME_derivative) and
    plant with the shim into a uniquely named shared library."""
    folder = Path(folder).resolve()
    p = spec.name
    lay = layout or plan.layout_of(spec)
    shim = workdir / f"{p}_shim.c"
    shim.write_text(environment().get_template("binding_shim.c.j2").render(
        p=p, fields=[e.element for e in lay.entries], nr=plan.of(spec).nr))
    try:  # the library of this content, compiled once (toolchain.compile_shared; the tests share its cache)
        lib = compile_shared([folder / f"{p}.c", folder / f"{p}_sim.c", folder / f"{p}_plant.c", shim],
                             [*CFLAGS, *extra_flags, f"-I{folder}"], headers=tuple(sorted(folder.glob("*.h"))),
                             what=str(folder))
    except ToolMissing:
        raise  # what the machine lacks, not a compile error
    except ToolError as e:
        raise CompileError(f"compiling {folder} failed:\n{e}") from None
    return lib


class CController:
    """A generated controller compiled and loaded into this process."""

    def __init__(self, folder: str | Path, workdir: str | Path | None = None):
        self.folder = Path(folder)
        self.spec = load_spec(self.folder)
        self._tmp = None
        if workdir is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="cfgen-")
            workdir = self._tmp.name
        self.layout = plan.layout_of(self.spec)
        self.lib_path = compile_library(self.folder, self.spec, Path(workdir), layout=self.layout)
        self.lib = ctypes.CDLL(str(self.lib_path))
        self.n = self.spec.n
        self.nw = self.layout.size
        self.real = ctypes.c_float if self.spec.codegen.real == "float" else ctypes.c_double
        self.dtype = np.float32 if self.spec.codegen.real == "float" else np.float64
        self.dt = self.spec.codegen.dt
        self.nr = plan.of(self.spec).nr  # NAME_NR: r = (y_r, y_r')
        self._bind_controller()
        self._bind_shim()
        self._init(self._state)
        self.status = STATUS["OK"]  # of the last output, derivative or step call

    def _bind_controller(self) -> None:
        """The folder's functions, typed: NAME_init, _init_at (None: a folder from before it), _output,
        _derivative, _step and _plant."""
        p, rp = self.spec.name, ctypes.POINTER(self.real)
        self._init = getattr(self.lib, f"{p}_init")
        self._init.argtypes = [ctypes.c_void_p]
        self._output = getattr(self.lib, f"{p}_output")
        self._derivative = getattr(self.lib, f"{p}_derivative")
        self._step = getattr(self.lib, f"{p}_step")
        self._init_at = getattr(self.lib, f"{p}_init_at", None)  # None: a folder from before NAME_init_at
        rin = rp if self.nr > 1 else self.real
        for fn in (self._output, self._step, self._derivative):
            fn.argtypes = [ctypes.c_void_p, rp, rin, rp]
            fn.restype = ctypes.c_uint8  # NAME_status: uint8_t
        if self._init_at is not None:
            self._init_at.argtypes = [ctypes.c_void_p, rp, rin]
            self._init_at.restype = ctypes.c_uint8
        self._plant = getattr(self.lib, f"{p}_plant")
        self._plant.argtypes = [rp, self.real, rp]
        self._plant.restype = None

    def _bind_shim(self) -> None:
        """The shim's functions (templates/binding_shim.c.j2), typed, and the state structs they fill:
        the persistent one `step` runs on and a scratch one."""
        rp = ctypes.POINTER(self.real)
        size = self.lib.cfgen_shim_state_size
        size.restype = ctypes.c_size_t
        self._state = ctypes.create_string_buffer(int(size()))
        self._scratch = ctypes.create_string_buffer(int(size()))
        self._set, self._get = self.lib.cfgen_shim_set, self.lib.cfgen_shim_get
        self._set.argtypes = self._get.argtypes = [ctypes.c_void_p, rp]
        self._u_last = self.lib.cfgen_shim_u_last
        self._u_last.argtypes = [ctypes.c_void_p]
        self._u_last.restype = self.real
        self._loop = self.lib.cfgen_shim_loop
        dp = ctypes.POINTER(ctypes.c_double)
        self._loop.argtypes = [ctypes.c_void_p, ctypes.c_void_p, dp, dp, dp, ctypes.c_long, ctypes.c_double,
                               ctypes.c_long, ctypes.c_double, ctypes.c_double, dp, dp, dp,
                               ctypes.POINTER(ctypes.c_long)]
        self._loop.restype = ctypes.c_long

    @property
    def refused(self) -> bool:
        """Whether the last call refused its sample (an NAME_ERR_* status)."""
        return bool(self.status & ERR_MASK)

    @property
    def u_last(self) -> float:
        """u_last of the persistent struct `step` runs on: the u of its last good sample."""
        return float(self._u_last(self._state))

    def reset(self) -> None:
        """NAME_init on the persistent struct (u_last back to its initial value)."""
        self._init(self._state)

    def init_at(self, x, y_r) -> np.ndarray:
        """NAME_init_at on the persistent struct `step` runs on (like `reset`, from the measurement x and
        the reference); sets `status` and returns the start as a flat state."""
        if self._init_at is None:
            raise AttributeError(f"{self.folder} has no {self.spec.name}_init_at: it was generated before it "
                                 "existed (build it again)")
        _, xp = self._vec(x, self.n)
        self.status = self._init_at(self._state, xp, self._rin(y_r))
        out = np.empty(self.nw, dtype=self.dtype)
        self._get(self._state, out.ctypes.data_as(ctypes.POINTER(self.real)))
        return out.astype(np.float64)

    def _vec(self, v, size: int):
        a = np.ascontiguousarray(v, dtype=self.dtype).reshape(-1)
        if a.size != size:
            raise ValueError(f"expected {size} values, got {a.size}")
        return a, a.ctypes.data_as(ctypes.POINTER(self.real))

    def _rin(self, y_r):
        """The reference argument: a real, or a pointer to r[NAME_NR] (kept alive by the caller's frame)."""
        if self.nr == 1:
            return self.real(y_r)
        a = np.ascontiguousarray(y_r, dtype=self.dtype).reshape(-1)
        if a.size != self.nr:
            raise ValueError(f"expected r = (y_r, y_r'), got {a.size} values")
        self._r_keep = a
        return a.ctypes.data_as(ctypes.POINTER(self.real))

    def initial_state(self) -> np.ndarray:
        out = np.empty(self.nw, dtype=self.dtype)
        self._init(self._scratch)
        self._get(self._scratch, out.ctypes.data_as(ctypes.POINTER(self.real)))
        return out.astype(np.float64)

    def output(self, state, x, y_r) -> float:
        _, sp = self._vec(state, self.nw)
        _, xp = self._vec(x, self.n)
        self._init(self._scratch)
        self._set(self._scratch, sp)
        u = self.real()
        self.status = self._output(self._scratch, xp, self._rin(y_r), ctypes.byref(u))
        return float(u.value)

    def derivative(self, state, x, y_r) -> np.ndarray:
        _, sp = self._vec(state, self.nw)
        _, xp = self._vec(x, self.n)
        self._init(self._scratch)
        self._set(self._scratch, sp)
        out = np.empty(self.nw, dtype=self.dtype)
        self.status = self._derivative(self._scratch, xp, self._rin(y_r), out.ctypes.data_as(ctypes.POINTER(self.real)))
        return out.astype(np.float64)

    def step(self, state, x, y_r) -> tuple[float, np.ndarray]:
        """u and the next state, by NAME_step on the persistent struct (loaded from `state`)."""
        a, sp = self._vec(state, self.nw)
        _, xp = self._vec(x, self.n)
        self._set(self._state, sp)
        u = self.real()
        self.status = self._step(self._state, xp, self._rin(y_r), ctypes.byref(u))
        out = np.empty(self.nw, dtype=self.dtype)
        self._get(self._state, out.ctypes.data_as(ctypes.POINTER(self.real)))
        return float(u.value), out.astype(np.float64)

    def plant(self, x, u) -> np.ndarray:
        _, xp = self._vec(x, self.n)
        out = np.empty(self.n, dtype=self.dtype)
        self._plant(xp, self.real(u), out.ctypes.data_as(ctypes.POINTER(self.real)))
        return out.astype(np.float64)

    def sampled_loop(self, x0, s0, r, dt: float, substeps: int, x_limit: float, state_limit: float):
        """The sampled-data loop of `simulation.simulate_sampled` with this controller and its own
        `plant`, in one C call (bit-identical to stepping it from Python): r is (K+1, NR) reference
        inputs; returns X, S, U, status up to and including the last sample recorded."""
        r = np.ascontiguousarray(r, dtype=np.float64).reshape(len(r), -1)
        if r.shape[1] != self.nr:
            raise ValueError(f"expected {self.nr} reference reals per sample, got {r.shape[1]}")
        K = len(r) - 1
        x0 = np.ascontiguousarray(x0, dtype=np.float64)
        s0 = np.ascontiguousarray(s0, dtype=np.float64)
        X, S = np.full((K + 1, self.n), np.nan), np.full((K + 1, self.nw), np.nan)
        U, status = np.full(K + 1, np.nan), np.zeros(K + 1, dtype=np.int64)
        dp = ctypes.POINTER(ctypes.c_double)
        last = self._loop(self._state, self._scratch, x0.ctypes.data_as(dp), s0.ctypes.data_as(dp),
                          r.ctypes.data_as(dp), K, float(dt), int(substeps), float(x_limit), float(state_limit),
                          X.ctypes.data_as(dp), S.ctypes.data_as(dp), U.ctypes.data_as(dp),
                          status.ctypes.data_as(ctypes.POINTER(ctypes.c_long)))
        m = int(last) + 1
        self.status = int(status[m - 1])
        return X[:m], S[:m], U[:m], status[:m]
