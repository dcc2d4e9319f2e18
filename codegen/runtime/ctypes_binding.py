"""ctypes_binding.py - the generic half of every generated binding: checked structs and arrays, Library and its handles.

A generated `<m>_binding.py` holds only what differs per mechanism (names, sizes,
the ctypes field lists of its structs, the status table, the digest) and
subclasses `Config` and `Library` from here. Everything a binding does with those
lives once in this module, which imports neither SymPy, CasADi nor the code generator.
"""
from __future__ import annotations

import ctypes
from pathlib import Path
from types import ModuleType, SimpleNamespace
from collections.abc import Callable
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike

from codegen.runtime.actuators import ActuatorMethods
from codegen.runtime.regressor import RegressorMethods
from codegen.spec.contract import BINDING_API, DEFAULT_REGION_HYSTERESIS_DEG, DEFAULT_WATCHDOG_LIMIT
from codegen.spec.errors import BuildError, number

API = BINDING_API   # the interface a generated binding is written against; one generated for another is refused

_REALS: dict[type, type[np.floating]] = {ctypes.c_double: np.float64, ctypes.c_float: np.float32}  # C -> numpy
_IP = ctypes.POINTER(ctypes.c_int)
_LONG = ctypes.c_long
# A C entry point of the library: ctypes types neither the arguments it is called with nor what it returns.
CFunction = Callable[..., Any]
CType = Any     # a struct field's ctypes type: typeshed's union of them has no array type's _length_, _type_


def _field(name: str, ctype: CType, value: object) -> object:
    """`value` for a configuration field of C type `ctype`; ValueError naming the field rather than a silent cast.

    A real field takes an int or float (numpy's included; not bool) that fits
    its real type; an integer field an int that fits its C type; an array field an
    array of its type or a sequence of its length of such numbers.
    """
    if isinstance(ctype, type) and issubclass(ctype, ctypes.Structure):
        if not isinstance(value, ctype):
            raise ValueError(f"{name}: expected a {ctype.__name__}, got {type(value).__name__}")
        return value
    if isinstance(ctype, type) and issubclass(ctype, ctypes.Array):
        if isinstance(value, ctype):
            return value
        if isinstance(value, (str, bytes, np.ma.MaskedArray)) or not isinstance(value, (list, tuple, np.ndarray)):
            raise ValueError(f"{name}: expected {ctype._length_} numbers, got {type(value).__name__}")
        if len(value) != ctype._length_:
            raise ValueError(f"{name}: expected {ctype._length_} numbers, got {len(value)}")
        return ctype(*(_field(f"{name}[{i}]", ctype._type_, v) for i, v in enumerate(value)))
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name}: expected a number, got {type(value).__name__} {number(value)}")
    real = _REALS.get(ctype)
    if real is not None:
        try:
            v = float(value)
        except OverflowError:
            raise ValueError(f"{name}: {number(value)} does not fit a {np.dtype(real).name}") from None
        if np.isfinite(v) and abs(v) > float(np.finfo(real).max):
            raise ValueError(f"{name}: {number(value)} does not fit a {np.dtype(real).name}")
        return v
    if not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name}: expected an integer, got {number(value)}")
    bits = 8 * ctypes.sizeof(ctype)
    if not -(2 ** (bits - 1)) <= int(value) < 2 ** (bits - 1):
        raise ValueError(f"{name}: {number(value)} does not fit a {bits}-bit C integer")
    return int(value)


def _field_types(struct: type[ctypes.Structure]) -> dict[str, CType]:
    """A struct's fields, name -> ctypes type."""
    return {f[0]: f[1] for f in struct._fields_}


class Config(ctypes.Structure):
    """A configuration struct whose fields are checked as they are set (by keyword, position or assignment)."""

    def __setattr__(self, name: str, value: object) -> None:
        ctype = _field_types(type(self)).get(name)
        if ctype is None:
            raise ValueError(f"{name}: not a field of {type(self).__name__}")
        super().__setattr__(name, _field(name, ctype, value))


class ControllerConfigBase(Config):
    """A controller configuration whose unset safety fields get their defaults (see __init__)."""

    def __init__(self, **fields: object) -> None:
        """Unset safety fields get their defaults: no region, DEFAULT_REGION_HYSTERESIS_DEG (1°) of hysteresis,
        no det check, zero-torque safe action, a jitter bound of half a period, and the watchdog after
        DEFAULT_WATCHDOG_LIMIT (10) samples."""
        super().__init__(**fields)
        n = _field_types(type(self))["region_min"]._length_
        if "region_min" not in fields:
            self.region_min = [-np.inf] * n
        if "region_max" not in fields:
            self.region_max = [np.inf] * n
        if "region_hysteresis" not in fields:
            self.region_hysteresis = np.radians(DEFAULT_REGION_HYSTERESIS_DEG)
        if "max_jitter_s" not in fields:
            self.max_jitter_s = 0.5 / self.rate_hz if self.rate_hz > 0 else 0.5e-3
        if "watchdog_limit" not in fields:
            self.watchdog_limit = DEFAULT_WATCHDOG_LIMIT


def _numbers(x: list | tuple, what: str) -> None:
    """Refuse, with a ValueError naming `what`, a list or tuple whose entries are not all real numbers.

    Entries are numbers (int, float, numpy integers and floats; not bool) or,
    for rows, lists, tuples or plain numeric numpy arrays of them: strings,
    bools, None, complex numbers, masked arrays and deeper nesting are refused
    rather than cast.
    """
    for row in x:
        if isinstance(row, (list, tuple)):
            items = row
        elif isinstance(row, np.ndarray):
            if isinstance(row, np.ma.MaskedArray) or row.dtype.kind not in "iuf":
                raise ValueError(f"{what}: expected numbers, got a {type(row).__name__} of dtype {row.dtype}")
            continue
        else:
            items = (row,)
        for v in items:
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
                raise ValueError(f"{what}: expected numbers, got {type(v).__name__} {number(v)}")


def rows(x: ArrayLike, width: int, what: str, real: type) -> np.ndarray:
    """x as a (rows, width) array of dtype `real` that C can read; ValueError naming `what` otherwise.

    A numpy array must already be a plain (not masked) array of dtype `real`,
    C-contiguous (no silent copy or cast); a list or tuple of numbers (or of
    rows of numbers) is converted; strings, bools and anything else are refused.
    """
    if isinstance(x, np.ma.MaskedArray):
        raise ValueError(f"{what}: expected a plain {np.dtype(real).name} array, got a masked array "
                         "(its mask would be ignored; use x.filled(...) or drop the masked rows)")
    if isinstance(x, np.ndarray):
        if x.dtype != real:
            raise ValueError(f"{what}: expected a {np.dtype(real).name} array, got dtype {x.dtype}")
        if not x.flags.c_contiguous:
            raise ValueError(f"{what}: expected a C-contiguous array (use np.ascontiguousarray)")
        a = x
    elif isinstance(x, (list, tuple)):
        _numbers(x, what)
        try:
            a = np.array(x, dtype=real)
        except (TypeError, ValueError, OverflowError):
            raise ValueError(f"{what}: expected numbers that fit a {np.dtype(real).name}, got {x!r}") from None
    else:
        raise ValueError(f"{what}: expected a {np.dtype(real).name} array or a list of numbers, "
                         f"got {type(x).__name__}")
    if a.ndim == 1 and a.shape[0] == width:
        a = a.reshape(1, width)
    if a.ndim != 2 or a.shape[1] != width:
        raise ValueError(f"{what}: expected shape (n, {width}) or ({width},), got {np.shape(x)}")
    return a


def one(x: ArrayLike, width: int, what: str, real: type) -> np.ndarray:
    """A single row of `width` numbers (see `rows`)."""
    a = rows(x, width, what, real)
    if a.shape[0] != 1:
        raise ValueError(f"{what}: expected one row of {width}, got shape {a.shape}")
    return a[0]


def count(n: object, what: str) -> int:
    """n as a number of samples, 1 to 1e9; ValueError naming `what` otherwise."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= 10**9:
        raise ValueError(f"{what}: expected a positive integer, got {number(n)}")
    return int(n)


def status_text(table: dict[int, tuple[str, str]], code: int) -> str:
    """The name and meaning of a status code in a binding's STATUS table.

    `code` is checked as a C int field is (`_field`): an int or numpy integer that fits; a bool, a string
    or a float ("1", True, 1.5) is a ValueError naming `code`, not a silent cast to some status's text.
    """
    name, doc = table.get(cast(int, _field("code", ctypes.c_int, code)), ("UNKNOWN", "unknown status"))
    return f"{name} ({doc})"


class Library(ActuatorMethods, RegressorMethods):
    """A compiled mechanism library, loaded from `path` and checked against its binding's digest.

    A generated binding subclasses this with `binding` set to the binding module
    (its sizes, struct classes, batch table and digest); `lib.binding` is then the
    way to its configurations (`lib.binding.ControllerConfig`, `.PlantConfig`, ...).
    """

    binding: ModuleType

    def __init__(self, path: str | Path) -> None:
        b = self.binding
        if getattr(b, "API", None) != API:
            raise ImportError(f"{b.__file__}: generated for binding interface {getattr(b, 'API', None)}, this ccgen "
                              f"runs interface {API} (regenerate with `ccgen generate`)")
        self.path = Path(path)
        self.lib = ctypes.CDLL(str(self.path))
        self.name, self.real, self.n, self.n_full, self.n_log = b.MECHANISM, b.REAL, b.N, b.N_FULL, b.N_LOG
        # the file's `outputs`: a binding without them has neither constant, and its C no outputs entry point
        self.output_columns: tuple[str, ...] = tuple(getattr(b, "OUTPUT_COLUMNS", ()))
        self.n_outputs: int = getattr(b, "N_OUTPUTS", 0)
        digest = self._fn("digest", [], ctypes.c_char_p)
        built = digest().decode("ascii")
        if built != b.MECHANISM_DIGEST:
            raise ImportError(f"{self.path}: built from another generation of {self.name} (digest {built}, "
                              f"this binding's {b.MECHANISM_DIGEST})")
        dp, d = ctypes.POINTER(b.C_REAL), b.C_REAL
        self._batches = {}      # fn: (input names, input widths, output widths, its typed C batch function)
        for fn, (names, ins, outs) in b.BATCHES.items():
            c_fn = self._fn(f"{fn}_batch", [_LONG] + [dp] * (len(ins) + len(outs)) + [_IP])
            self._batches[fn] = (names, ins, outs, c_fn)
        ptr = ctypes.POINTER
        C, CC, P, PC, S = b.Controller, b.ControllerConfig, b.Plant, b.PlantConfig, b.Simulation
        PP = b.PlantParams
        self.n_theta = b.N_THETA
        self._c = SimpleNamespace(   # the typed C entry points the methods and handles call
            controller_init=self._fn("controller_init", [ptr(C), ptr(CC)]),
            controller_step=self._fn("controller_step", [ptr(C), dp, dp, dp]),
            controller_step_timed=self._fn("controller_step_timed", [ptr(C), dp, dp, d, dp]),
            controller_reset=self._fn("controller_reset", [ptr(C)]),
            plant_init=self._fn("plant_init", [ptr(P), ptr(PC), dp, dp]),
            plant_step=self._fn("plant_step", [ptr(P), dp]),
            plant_run=self._fn("plant_run", [ptr(PC), dp, dp, _LONG, dp, dp, ptr(_LONG)]),
            simulate=self._fn("simulate", [ptr(CC), ptr(PC), dp, dp, _LONG, dp, _IP, ptr(_LONG)]),
            simulate_init=self._fn("simulate_init", [ptr(S), ptr(CC), ptr(PC), dp, dp, _LONG]),
            simulate_chunk=self._fn("simulate_chunk", [ptr(S), _LONG, dp, _IP, ptr(_LONG)]),
            plant_params_nominal=self._fn("plant_params_nominal", [ptr(PP)]),
            plant_theta=self._fn("plant_theta", [ptr(PP), dp]),
            forward_dynamics_theta=self._fn("forward_dynamics_theta", [dp, dp, dp, dp, dp]),
        )
        self._dp = dp

    def _fn(self, suffix: str, argtypes: list[type], restype: type | None = ctypes.c_int) -> CFunction:
        """The C function <mechanism>_<suffix>, typed."""
        f = getattr(self.lib, f"{self.name}_{suffix}")
        f.argtypes, f.restype = argtypes, restype
        return f

    def _rows(self, x: ArrayLike, width: int, what: str) -> np.ndarray:
        return rows(x, width, what, self.real)

    def _one(self, x: ArrayLike, width: int, what: str) -> np.ndarray:
        return one(x, width, what, self.real)

    def batch(self, fn: str, *inputs: ArrayLike) -> tuple[list[np.ndarray], np.ndarray]:
        """Apply the C function `fn` to every row of the inputs: (outputs, status per row)."""
        if fn not in self._batches:   # a tree generated before the entry point existed, by the same version
            raise BuildError(f"{self.path}: {self.name} was generated without {fn} (by an earlier ccgen); "
                             f"regenerate it with `ccgen generate`")
        names, ins, outs, f = self._batches[fn]
        if len(inputs) != len(ins):
            raise ValueError(f"{fn}: expected {len(ins)} input arrays, got {len(inputs)}")
        arrays = [self._rows(x, w, f"{fn}: {nm}") for x, w, nm in zip(inputs, ins, names)]
        n = arrays[0].shape[0]
        for a, nm in zip(arrays, names):
            if a.shape[0] != n:
                raise ValueError(f"{fn}: {nm} has {a.shape[0]} rows, expected {n}")
        results = [np.zeros((n, w), dtype=self.real) for w in outs]
        status = np.zeros(n, dtype=np.intc)
        f(n, *[a.ctypes.data_as(self._dp) for a in arrays], *[r.ctypes.data_as(self._dp) for r in results],
          status.ctypes.data_as(_IP))
        return results, status

    def sigma(self, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """q' = σ(q) for rows of q: (qp (rows, N_FULL), status)."""
        (qp,), st = self.batch("sigma", q)
        return qp, st

    def sigma_from(self, q: ArrayLike, guess: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """σ(q) warm-started from guess rows: (qp, residual max|φ| in m, status)."""
        (qp, res), st = self.batch("sigma_from", q, guess)
        return qp, res[:, 0], st

    def model(self, q: ArrayLike, qdot: ArrayLike) -> dict[str, np.ndarray]:
        """qp, D (rows, N, N), Cqdot, g and status at rows of (q, q̇)."""
        (qp, D, Cqd, g), st = self.batch("model", q, qdot)
        return {"qp": qp, "D": D.reshape(-1, self.n, self.n), "Cqdot": Cqd, "g": g, "status": st}

    def coriolis(self, q: ArrayLike, qdot: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """C(q, q̇) as (rows, N, N), and status."""
        (C,), st = self.batch("coriolis", q, qdot)
        return C.reshape(-1, self.n, self.n), st

    def gravity(self, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """g(q), N m, and status."""
        (g,), st = self.batch("gravity", q)
        return g, st

    def potential(self, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """V(q), J, and status."""
        (V,), st = self.batch("potential", q)
        return V[:, 0], st

    def det(self, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """det ψ_q' at σ(q), and status (reported even below the threshold)."""
        (d,), st = self.batch("det", q)
        return d[:, 0], st

    def forward_dynamics(self, q: ArrayLike, qdot: ArrayLike, u: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """q̈ solving D q̈ = u − C q̇ − g, rad/s², and status."""
        (qdd,), st = self.batch("forward_dynamics", q, qdot, u)
        return qdd, st

    def plant_params_nominal(self) -> ctypes.Structure:
        """The mechanism file's inertial parameters as a PlantParams (no payload), from C."""
        p = self.binding.PlantParams()
        self._c.plant_params_nominal(ctypes.byref(p))
        return p

    def plant_theta(self, params: ctypes.Structure) -> tuple[np.ndarray, int]:
        """The plant's run-time inertial parameters theta (N_THETA) from a PlantParams, and the C status."""
        theta = np.zeros(self.n_theta, dtype=self.real)
        st = self._c.plant_theta(ctypes.byref(params), theta.ctypes.data_as(self._dp))
        return theta, int(st)

    def forward_dynamics_theta(self, theta: ArrayLike, q: ArrayLike, qdot: ArrayLike,
                               u: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """q̈ under run-time inertial parameters theta (plant_theta's), per row of (q, q̇, u), and status."""
        th = self._one(theta, self.n_theta, "theta")
        qa, qda, ua = (self._rows(x, self.n, w) for x, w in ((q, "q"), (qdot, "qdot"), (u, "u")))
        out = np.zeros((qa.shape[0], self.n), dtype=self.real)
        status = np.zeros(qa.shape[0], dtype=np.intc)
        for i in range(qa.shape[0]):
            status[i] = self._c.forward_dynamics_theta(th.ctypes.data_as(self._dp), qa[i].ctypes.data_as(self._dp),
                                                       qda[i].ctypes.data_as(self._dp), ua[i].ctypes.data_as(self._dp),
                                                       out[i].ctypes.data_as(self._dp))
        return out, status

    def inverse_dynamics(self, q: ArrayLike, qdot: ArrayLike, qddot: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """u = D q̈ + C q̇ + g, N m (N for a prismatic coordinate), and status."""
        (u,), st = self.batch("inverse_dynamics", q, qdot, qddot)
        return u, st

    def outputs(self, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """The world poses of the mechanism's `outputs` at σ(q): (rows, N_OUTPUTS) in the order of
        OUTPUT_COLUMNS (m; a link's rotation matrix row-major), and status (σ's; zero rows where non-zero);
        ValueError for a mechanism whose file has no `outputs` (it has no such entry point)."""
        if not self.n_outputs:
            raise ValueError(f"{self.name}: the mechanism has no outputs (list links and points in its file's "
                             "`outputs = [...]`)")
        (out,), st = self.batch("outputs", q)
        return out, st

    # ---- controller, plant and runs -------------------------------------

    def controller(self, cfg: Config) -> ControllerHandle:
        """A controller instance, initialised (raises RuntimeError on a bad configuration)."""
        return ControllerHandle(self, cfg)

    def plant(self, cfg: Config, q0: ArrayLike, qdot0: ArrayLike) -> PlantHandle:
        """A plant instance at (q0, q̇0)."""
        return PlantHandle(self, cfg, q0, qdot0)

    def simulate(self, ccfg: Config, pcfg: Config, q0: ArrayLike, qdot0: ArrayLike,
                 n_samples: int) -> tuple[np.ndarray, np.ndarray, int]:
        """A whole closed-loop run in one C call: (log (rows, N_LOG): t, q, q̇, u; status per row; run status)."""
        q0a, qd0a = self._one(q0, self.n, "q0"), self._one(qdot0, self.n, "qdot0")
        count(n_samples, "n_samples")
        log = np.zeros((n_samples, self.n_log), dtype=self.real)
        status = np.zeros(n_samples, dtype=np.intc)
        done = _LONG(0)
        st = self._c.simulate(ctypes.byref(ccfg), ctypes.byref(pcfg), q0a.ctypes.data_as(self._dp),
                              qd0a.ctypes.data_as(self._dp), n_samples, log.ctypes.data_as(self._dp),
                              status.ctypes.data_as(_IP), ctypes.byref(done))
        return log[: done.value], status[: done.value], int(st)

    def simulation(self, ccfg: Config, pcfg: Config, q0: ArrayLike, qdot0: ArrayLike,
                   n_samples: int) -> SimulationHandle:
        """The same run as `simulate`, taken a chunk at a time (raises RuntimeError on a bad configuration)."""
        return SimulationHandle(self, ccfg, pcfg, q0, qdot0, n_samples)

    def plant_run(self, cfg: Config, q0: ArrayLike, qdot0: ArrayLike, u: ArrayLike) -> tuple[np.ndarray, int]:
        """Open loop in one C call: u rows (N m) held one period each; returns (states (rows, 2N): q, q̇; status)."""
        q0a, qd0a = self._one(q0, self.n, "q0"), self._one(qdot0, self.n, "qdot0")
        ua = self._rows(u, self.n, "u")
        log = np.zeros((ua.shape[0], 2 * self.n), dtype=self.real)
        done = _LONG(0)
        st = self._c.plant_run(ctypes.byref(cfg), q0a.ctypes.data_as(self._dp), qd0a.ctypes.data_as(self._dp),
                               ua.shape[0], ua.ctypes.data_as(self._dp), log.ctypes.data_as(self._dp),
                               ctypes.byref(done))
        return log[: done.value], int(st)

    def status_text(self, code: int) -> str:
        """The name and meaning of a status code."""
        return status_text(self.binding.STATUS, code)


class ControllerHandle:
    """One controller's state, driven sample by sample from Python."""

    def __init__(self, lib: Library, cfg: Config) -> None:
        self.lib, self.state = lib, lib.binding.Controller()
        st = lib._c.controller_init(ctypes.byref(self.state), ctypes.byref(cfg))
        if st:
            raise RuntimeError(f"controller_init: {lib.status_text(st)}")
        self._u = np.zeros(lib.n, dtype=lib.real)
        self._up = self._u.ctypes.data_as(lib._dp)

    def step(self, q: ArrayLike, qdot: ArrayLike, dt: float | None = None) -> tuple[np.ndarray, int]:
        """One sample, dt s after the previous (default: exactly one period): (u, N m; status)."""
        lib = self.lib
        qa, qda = lib._one(q, lib.n, "q"), lib._one(qdot, lib.n, "qdot")
        if dt is None:
            st = lib._c.controller_step(ctypes.byref(self.state), qa.ctypes.data_as(lib._dp),
                                        qda.ctypes.data_as(lib._dp), self._up)
        else:
            if isinstance(dt, bool) or not isinstance(dt, (int, float, np.floating, np.integer)):
                raise ValueError(f"dt: expected a number of seconds, got {number(dt)}")
            try:
                dt = float(dt)
            except OverflowError:
                raise ValueError(f"dt: {number(dt)} does not fit a float") from None
            st = lib._c.controller_step_timed(ctypes.byref(self.state), qa.ctypes.data_as(lib._dp),
                                              qda.ctypes.data_as(lib._dp), dt, self._up)
        return self._u.copy(), int(st)

    def reset(self) -> int:
        """Leave safe mode and forget the previous sample."""
        return int(self.lib._c.controller_reset(ctypes.byref(self.state)))


class PlantHandle:
    """One plant's state, advanced one control period at a time."""

    def __init__(self, lib: Library, cfg: Config, q0: ArrayLike, qdot0: ArrayLike) -> None:
        self.lib, self.state = lib, lib.binding.Plant()
        q0a, qd0a = lib._one(q0, lib.n, "q0"), lib._one(qdot0, lib.n, "qdot0")
        st = lib._c.plant_init(ctypes.byref(self.state), ctypes.byref(cfg), q0a.ctypes.data_as(lib._dp),
                            qd0a.ctypes.data_as(lib._dp))
        if st:
            raise RuntimeError(f"plant_init: {lib.status_text(st)}")

    @property
    def q(self) -> np.ndarray:
        """The true position, rad."""
        return np.array(self.state.q[:])

    @property
    def qdot(self) -> np.ndarray:
        """The true velocity, rad/s."""
        return np.array(self.state.qdot[:])

    def step(self, u: ArrayLike) -> int:
        """Advance one control period holding u (N m); returns the status."""
        ua = self.lib._one(u, self.lib.n, "u")
        return int(self.lib._c.plant_step(ctypes.byref(self.state), ua.ctypes.data_as(self.lib._dp)))


class SimulationHandle:
    """A closed-loop run's state in C, advanced a chunk of samples at a time."""

    def __init__(self, lib: Library, ccfg: Config, pcfg: Config, q0: ArrayLike, qdot0: ArrayLike,
                 n_samples: int) -> None:
        self.lib, self.state = lib, lib.binding.Simulation()
        q0a, qd0a = lib._one(q0, lib.n, "q0"), lib._one(qdot0, lib.n, "qdot0")
        st = lib._c.simulate_init(ctypes.byref(self.state), ctypes.byref(ccfg), ctypes.byref(pcfg),
                               q0a.ctypes.data_as(lib._dp), qd0a.ctypes.data_as(lib._dp),
                               count(n_samples, "n_samples"))
        if st:
            raise RuntimeError(f"simulate_init: {lib.status_text(st)}")

    @property
    def n_samples(self) -> int:
        """Samples in the whole run."""
        return int(self.state.n_samples)

    @property
    def rows(self) -> int:
        """Samples logged so far."""
        return int(self.state.next)

    @property
    def status(self) -> int:
        """The run's status: 0 while it goes on or once it completed, else the plant error that stopped it."""
        return int(self.state.status)

    @property
    def over(self) -> bool:
        """True once every sample is logged or a plant error stopped the run."""
        return self.status != 0 or self.rows >= self.n_samples

    def chunk(self, max_rows: int) -> tuple[np.ndarray, np.ndarray]:
        """The next samples, at most max_rows: (log (rows, N_LOG): t, q, q̇, u; status per row)."""
        lib = self.lib
        n = min(count(max_rows, "max_rows"), max(self.n_samples - self.rows, 0))
        log = np.zeros((n, lib.n_log), dtype=lib.real)
        status = np.zeros(n, dtype=np.intc)
        done = _LONG(0)
        if n:
            lib._c.simulate_chunk(ctypes.byref(self.state), n, log.ctypes.data_as(lib._dp),
                               status.ctypes.data_as(_IP), ctypes.byref(done))
        return log[: done.value], status[: done.value]
