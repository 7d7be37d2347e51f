"""Stability limit of the explicit motor-cart coupling (communication step, s).

The master holds the motor torque M(w) constant over a communication step h,
computed from the shaft speed at the start of the step (Gauss-Seidel) or from
the speed one step earlier (Jacobi, the motor's output is read before its input
is set). The slope k = dM/dw < 0 of the characteristic acts on the rotor as a
damper; applied explicitly it is a feedback delayed by the hold. With the rotor
inertia J alone (J1 for the travel drive, J4 + m2 R^2 for the hoist) the
recursion is w_{n+1} - w* = (1 - h|k|/J)(w_n - w*) for Gauss-Seidel, stable for

    h < 2 J / |k|        (Gauss-Seidel)     and     h < J / |k|     (Jacobi)

(Jacobi: z^2 - z + h|k|/J = 0). ``limit`` computes the exact limit of the
linearized 6-DOF cart with the zero-order hold (spectral radius of the sampled
system equal to 1): the coupling spring c1 lets part of the torque step reach J2,
J3 and the cart within the step, so the true limit lies somewhat above the
rigid-rotor estimate.

``limit`` is computed once per parameter set: the result is kept in memory and in
a small file cache (``<cache>/stability/<sha256>.json``, ``<cache>`` =
``$RAILCART_CACHE_DIR``, else ``$XDG_CACHE_HOME/railcart``, else
``~/.cache/railcart``, created 0o700). The key hashes the cart values, the drives,
the direction, ``h_max`` and the source of this module and the physics it uses, so
a code change starts afresh. A cache folder not owned by the user, or writable by
group or others, is not used. scipy is imported only to compute a missing entry.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import stat
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from railcart.physics import motor
from railcart.physics.cart import I_V, Cart, Inputs

N_Q = 12  # th1, th2, th3, q4, q5, q6, dq1..dq6
KEEP = [0, 1, 2, 5, 6, 7, 8, 9, 10, 11]  # q4 and q5 dropped: cart position and rope length frozen
I_DQ1, I_DQ5 = KEEP.index(6), KEEP.index(10)


@dataclass(frozen=True)
class DriveSlope:
    """A drive at its operating point: shaft speed w (rad/s), slope k = dM/dw (N·m·s/rad)."""

    role: str
    w: float
    M: float
    k: float
    inertia: float  # rotor-side inertia the torque acts on first (kg·m2)

    @property
    def rigid_limit(self) -> float:
        """2 J/|k| (s): the Gauss-Seidel limit of the rotor alone (Jacobi: half of it)."""
        return 2.0 * self.inertia / abs(self.k) if self.k < 0 else math.inf


@dataclass(frozen=True)
class Limit:
    """Largest stable communication step (s) per algorithm, and the drives it follows from."""

    gauss_seidel: float
    jacobi: float
    drives: tuple[DriveSlope, ...]

    def for_algorithm(self, algorithm: str) -> float:
        return self.gauss_seidel if algorithm == "gauss-seidel" else self.jacobi

    def describe(self) -> str:
        parts = [f"{d.role}: w = {d.w:.4g} rad/s, dM/dw = {d.k:.4g} N.m.s/rad, J = {d.inertia:.4g} kg.m2, "
                 f"2J/|k| = {d.rigid_limit * 1e3:.3g} ms" for d in self.drives]
        return (f"stable communication step: Gauss-Seidel h < {self.gauss_seidel * 1e3:.3g} ms, "
                f"Jacobi h < {self.jacobi * 1e3:.3g} ms (" + "; ".join(parts) + ")")


def operating_point(role: str, d: motor.Drive, values: dict, direction: int = 1) -> DriveSlope | None:
    """Steady speed where the drive balances its static load (travel: W r; hoist: m2 g R)."""
    if role == "travel":
        load, J = values["W"] * values["r"], values["J1"]
    else:
        load, J = values["m2"] * values["g"] * values["R"], values["J4"] + values["m2"] * values["R"] ** 2
    w_ref = d.characteristic.n_ref * motor.RPM / d.i  # shaft speed at n_ref (rad/s)
    f = lambda w: d.evaluate(w, direction).M - (load if role == "hoist" or direction > 0 else -load)  # noqa: E731
    lo, hi = (0.0, 3.0 * w_ref) if direction > 0 else (-3.0 * w_ref, 0.0)
    from scipy.optimize import brentq

    grid = np.linspace(lo, hi, 601)
    vals = [f(w) for w in grid]
    roots = [brentq(f, a, b) for a, b, fa, fb in zip(grid[:-1], grid[1:], vals[:-1], vals[1:]) if fa * fb < 0]
    if not roots:
        return None
    # the stable root: where the torque falls with speed
    dw = 1e-6 * max(w_ref, 1e-3)
    best = None
    for w in roots:
        k = (d.evaluate(w + dw, direction).M - d.evaluate(w - dw, direction).M) / (2 * dw)
        if k < 0 and (best is None or abs(w) < abs(best[0])):
            best = (w, k)
    if best is None:
        return None
    return DriveSlope(role, best[0], float(d.evaluate(best[0], direction).M), best[1], J)


def _linearize(cart: Cart, y0: np.ndarray, u0: Inputs):
    """A (12x12 -> kept) and B (for M1, M2) of dx/dt at y0, u0 by central differences."""
    modes = [1, 1, 1]
    n = N_Q

    def f(y, u):
        return cart.rhs(y, u, modes)[:n]

    A = np.zeros((n, n))
    B = np.zeros((n, 2))
    for j in range(n):
        e = 1e-7 * max(1.0, abs(y0[j]))
        yp, ym = y0.copy(), y0.copy()
        yp[j] += e
        ym[j] -= e
        A[:, j] = (f(yp, u0) - f(ym, u0)) / (2 * e)
    for j, name in enumerate(("M1", "M2")):
        e = 1.0
        B[:, j] = (f(y0, u0._replace(**{name: getattr(u0, name) + e}))
                   - f(y0, u0._replace(**{name: getattr(u0, name) - e}))) / (2 * e)
    return A[np.ix_(KEEP, KEEP)], B[KEEP]


def spectral_radius(A, B, K, h: float, algorithm: str) -> float:
    """Of the sampled loop x' = A x + B u, u = K x held over h (Jacobi: from one step earlier)."""
    from scipy.linalg import expm

    n = A.shape[0]
    M = np.zeros((n + 2, n + 2))
    M[:n, :n], M[:n, n:] = A, B
    E = expm(M * h)
    Phi, Gam = E[:n, :n], E[:n, n:]
    if algorithm == "gauss-seidel":
        T = Phi + Gam @ K
    else:
        T = np.zeros((2 * n, 2 * n))
        T[:n, :n], T[:n, n:], T[n:, :n] = Phi, Gam @ K, np.eye(n)
    return float(np.max(np.abs(np.linalg.eigvals(T))))


def limit(values: dict, travel: motor.Drive | None, hoist: motor.Drive | None,
          hoist_direction: int = 1, h_max: float = 1.0, cache: bool = True) -> Limit:
    """Stability limits (s) of the explicit coupling for these drives at their operating points.

    math.inf when no drive has a falling characteristic there (nothing to destabilize).
    cache: look the result up (and store it) in memory and in the file cache (module docstring).
    """
    if not cache:
        return compute_limit(values, travel, hoist, hoist_direction, h_max)
    key = cache_key(values, travel, hoist, hoist_direction, h_max)
    if key in _memory:
        return _memory[key]
    lim = _read(key)
    if lim is None:
        lim = compute_limit(values, travel, hoist, hoist_direction, h_max)
        _write(key, lim)
    _memory[key] = lim
    return lim


def compute_limit(values: dict, travel: motor.Drive | None, hoist: motor.Drive | None,
                  hoist_direction: int = 1, h_max: float = 1.0) -> Limit:
    """``limit`` without the cache."""
    from scipy.optimize import brentq

    cart = Cart(values)
    slopes = []
    y0 = np.zeros(15)
    u0 = Inputs(0.0, 0.0, 0.0, 0.0)
    K = np.zeros((2, len(KEEP)))
    if travel is not None and (s := operating_point("travel", travel, values)) is not None:
        slopes.append(s)
        y0[I_V:I_V + 3] = s.w
        y0[I_V + 3] = s.w * values["r"]
        u0 = u0._replace(M1=s.M)
        K[0, I_DQ1] = s.k
    if hoist is not None and (s := operating_point("hoist", hoist, values, hoist_direction)) is not None:
        slopes.append(s)
        y0[I_V + 4] = s.w
        u0 = u0._replace(M2=s.M)
        K[1, I_DQ5] = s.k
    if not slopes:
        return Limit(math.inf, math.inf, ())
    A, B = _linearize(cart, y0, u0)
    out = {}
    for alg in ("gauss-seidel", "jacobi"):
        g = lambda h, a=alg: spectral_radius(A, B, K, h, a) - (1.0 + 1e-7)  # noqa: E731
        hs = np.geomspace(1e-5, h_max, 120)
        prev = hs[0]
        found = math.inf
        for h in hs:
            if g(h) > 0:
                found = brentq(g, prev, h, xtol=1e-7, rtol=1e-4) if g(prev) < 0 else h
                break
            prev = h
        out[alg] = found
    return Limit(out["gauss-seidel"], out["jacobi"], tuple(slopes))


# ---- the cache ------------------------------------------------------------------------------
CACHE_VERSION = 1
MAX_ENTRIES = 512  # files in the cache folder; the oldest half is removed beyond that
#: the sources whose change may change a limit (this module, the cart's equations, the motor)
_SOURCES = (Path(__file__), Path(motor.__file__).with_name("cart.py"),
            Path(motor.__file__).with_name("generated.py"), Path(motor.__file__))
_memory: dict[str, Limit] = {}
_code_hash: str | None = None


def cache_folder() -> Path:
    """Where the limits are kept: <cache>/stability (see the module docstring)."""
    if os.environ.get("RAILCART_CACHE_DIR"):
        base = Path(os.environ["RAILCART_CACHE_DIR"])
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "railcart"
    return base / "stability"


def _code() -> str:
    global _code_hash
    if _code_hash is None:
        h = hashlib.sha256()
        for path in _SOURCES:
            h.update(path.read_bytes())
        _code_hash = h.hexdigest()
    return _code_hash


def cache_key(values: dict, travel: motor.Drive | None, hoist: motor.Drive | None,
              hoist_direction: int = 1, h_max: float = 1.0) -> str:
    """sha256 of everything ``limit`` depends on (floats by repr, i.e. exactly)."""
    data = {"version": CACHE_VERSION, "code": _code(),
            "values": sorted((str(k), repr(float(v))) for k, v in values.items()),
            "travel": repr(travel), "hoist": repr(hoist),
            "direction": int(hoist_direction), "h_max": repr(float(h_max))}
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def _trusted(folder: Path) -> bool:
    """folder is ours, a real folder and not writable by group or others."""
    try:
        st = folder.lstat()
    except OSError:
        return False
    return stat.S_ISDIR(st.st_mode) and st.st_uid == os.getuid() and not st.st_mode & 0o022


def _folder(create: bool) -> Path | None:
    folder = cache_folder()
    if create and not folder.exists():
        try:
            folder.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
            folder.mkdir(mode=0o700, exist_ok=True)
        except OSError:
            return None
    return folder if _trusted(folder.parent) and _trusted(folder) else None


def _read(key: str) -> Limit | None:
    folder = _folder(create=False)
    if folder is None:
        return None
    try:
        data = json.loads((folder / f"{key}.json").read_text())
        drives = tuple(DriveSlope(str(d["role"]), float(d["w"]), float(d["M"]), float(d["k"]),
                                  float(d["inertia"])) for d in data["drives"])
        lim = Limit(float(data["gauss_seidel"]), float(data["jacobi"]), drives)
    except (OSError, ValueError, KeyError, TypeError):
        return None  # missing or unreadable: computed again
    if math.isnan(lim.gauss_seidel) or math.isnan(lim.jacobi) or lim.gauss_seidel <= 0 or lim.jacobi <= 0:
        return None
    return lim


def _write(key: str, lim: Limit) -> None:
    folder = _folder(create=True)
    if folder is None:
        return
    data = {"gauss_seidel": lim.gauss_seidel, "jacobi": lim.jacobi, "drives": [asdict(d) for d in lim.drives]}
    try:
        entries = list(folder.glob("*.json"))
        if len(entries) >= MAX_ENTRIES:
            entries.sort(key=lambda p: p.stat().st_mtime)
            for old in entries[:len(entries) // 2]:
                old.unlink(missing_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
    except OSError:
        return  # a cache that cannot be written only costs time
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(data, f)
        os.replace(tmp, folder / f"{key}.json")
    except OSError:
        Path(tmp).unlink(missing_ok=True)
