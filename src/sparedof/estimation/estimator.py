"""The adaptive Jacobian estimator of Hosoda & Asada, eq. (4), with redundancy detection.

Ĵ ← Ĵ + (Δx − Ĵ Δθ) Kᵀ,  K = P Δθ / (ρ + Δθᵀ P Δθ), with P kept as U diag(d) Uᵀ
(Bierman) or plainly (eq. 5, the reference). See :mod:`sparedof.estimation.ud`.

No wind-up, by two documented mechanisms:

- dead zone: an update with |Δθ| ≤ ``dead_zone`` (rad) is skipped and leaves the
  state untouched (``update`` returns False). A robot at rest (Δθ = 0 or encoder
  noise below the dead zone) then neither forgets nor learns noise slopes. Set it a
  few times above the encoder noise;
- pivot clamp: each pivot d_j is clamped to ``d_max`` (rad⁻²) after forgetting, so a
  direction that is not excited stops forgetting once saturated. P stays bounded
  and positive definite however long the excitation stays in a subspace.

Bad input (wrong shape, NaN or inf, values so large that their squares overflow)
raises a :class:`~sparedof.errors.SparedofError` before anything is modified.

With a detector (:mod:`sparedof.estimation.detectors`), :attr:`J` is the estimate
truncated to the latched rank, Ĵ (I − N Nᵀ), and :attr:`redundant_directions` is N:
what a task spares to the tasks below it. Directions never excited are reported as
:attr:`unknown_directions` and are neither spared nor used (the estimate there is
still the prior). Known limit, not solved here: with camera noise on the paper's
arm at ρ = 0.8, weakly excited directions learn noise slopes; σ₁ of Ĵ spikes to
~10⁴–10⁵ px/rad (true 1.4·10³) at 0.1–0.5 px, and detection becomes unreliable
(at 0.1 px: late, or released and found again at 33 ms; three directions at 10 ms).
Noise-free, the gap detector finds the one direction within 0.5°.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np

from sparedof.errors import ConfigurationError, NonFiniteError, ShapeError, check_finite
from sparedof.estimation.detectors import DetectionEvent, Detector, make_detector
from sparedof.estimation.ud import (
    BiermanWork,
    PlainWork,
    bierman_update_array,
    bierman_update_lists,
    plain_update,
    ud_compose,
    ud_factor,
)

COVARIANCES = ("ud", "plain")
#: Up to this many joints, the UD update runs as a plain-Python loop (faster there).
PYTHON_MAX_N = 10


def _as_vector(name: str, value: Any, size: int) -> np.ndarray:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ShapeError(
            name, f"({size},) floats", f"{type(value).__name__} {value!r:.60}"
        ) from None


def _ro(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


class JacobianEstimator:
    """Recursive least-squares estimate of a task Jacobian from (Δθ, Δx) pairs.

    Args:
        J0: (m, n) initial estimate, task units per rad (e.g. px/rad).
        rho: forgetting factor in (0, 1] (the paper: 0.8).
        P0: (n, n) initial covariance, symmetric positive definite, rad⁻²
            (default identity).
        covariance: ``"ud"`` (Bierman, default) or ``"plain"`` (eq. 5 as printed,
            corrected; the reference).
        detector: None, ``"gap"``, ``"pivot"`` or a
            :class:`~sparedof.estimation.detectors.Detector` object (copied: read
            the estimator's own through :attr:`detector`).
        dead_zone: skip updates with |Δθ| ≤ dead_zone, rad (default 1e-6).
        d_max: clamp of each pivot (diagonal element for "plain") after
            forgetting, rad⁻² (default 1e10 · max diag P0; ``inf`` disables it).
        python_max_n: largest n for the pure-Python UD loop (default 10).
        **detector_options: passed to the detector named by ``detector``
            (e.g. ``gap=0.05``, ``refresh=5``, ``min_excitation=2.0``).

    Raises:
        ShapeError, NonFiniteError, ConfigurationError: on bad arguments.
    """

    def __init__(
        self,
        J0: Any,
        rho: float = 0.8,
        P0: Any = None,
        covariance: str = "ud",
        detector: str | Detector | None = None,
        *,
        dead_zone: float = 1e-6,
        d_max: float | None = None,
        python_max_n: int = PYTHON_MAX_N,
        **detector_options: Any,
    ) -> None:
        J = np.array(J0, dtype=float)
        if J.ndim != 2 or J.shape[0] < 1 or J.shape[1] < 1:
            raise ShapeError("J0", "(m, n) with m, n >= 1", J.shape)
        check_finite("J0", J)
        m, n = J.shape
        if not (isinstance(rho, (int, float, np.floating)) and 0.0 < rho <= 1.0):
            raise ConfigurationError(f"rho must be in (0, 1], got {rho!r}")
        if covariance not in COVARIANCES:
            raise ConfigurationError(f"unknown covariance {covariance!r}; valid: {COVARIANCES}")
        if P0 is None:
            P = np.eye(n)
        else:
            P = np.array(P0, dtype=float)
            if P.shape != (n, n):
                raise ShapeError("P0", f"({n}, {n})", P.shape)
            check_finite("P0", P)
        U, d = ud_factor(P)  # also validates symmetry and definiteness
        if not (dead_zone >= 0.0 and math.isfinite(dead_zone)):
            raise ConfigurationError(
                f"dead_zone must be a finite number >= 0 rad, got {dead_zone!r}"
            )
        if d_max is None:
            d_max = 1e10 * float(np.max(np.diag(P)))
        if not d_max > 0.0:
            raise ConfigurationError(f"d_max must be > 0 rad⁻², got {d_max!r}")
        if detector is None:
            if detector_options:
                raise ConfigurationError(
                    f"unknown options {sorted(detector_options)} (detector options need a detector)"
                )
            det = None
        else:
            det = make_detector(detector, **detector_options)
            if det is detector:  # a caller's object: never share its state between estimators
                det = copy.deepcopy(det)
            det.bind(n)

        self._m, self._n = m, n
        self._rho = float(rho)
        self._covariance = covariance
        self._dead2 = float(dead_zone) ** 2
        self._d_max = float(d_max)
        self._J = J
        self._e = np.empty(m)
        self._dJ = np.empty((m, n))
        self._py = covariance == "ud" and n <= python_max_n
        if covariance == "plain":
            self._Pm = P
            self._pwork = PlainWork(n)
        elif self._py:
            self._Ucols = [[float(U[i, j]) for i in range(j)] for j in range(n)]
            self._dl = [float(x) for x in d]
        else:
            self._Um, self._dm = U, d
            self._work = BiermanWork(n)
        self._detector = det
        self._E = np.zeros((n, n))
        self._Eh = np.empty((n, n))
        self._N = np.zeros((n, 0))
        self._events: list[DetectionEvent] = []
        self._steps = 0
        self._K = np.zeros(n)
        self._cache: dict[str, np.ndarray] = {}

    # ---------------------------------------------------------------- update
    def update(self, dtheta: Any, dx: Any) -> bool:
        """One step of eq. (4) and of the covariance update (and the detector).

        Args:
            dtheta: (n,) joint displacement over the step, rad | m.
            dx: (m,) sensor change over the step, task units (e.g. px).

        Returns:
            True if the update was applied, False if skipped by the dead zone.

        Raises:
            ShapeError: wrong shape. NonFiniteError: NaN/inf, or values whose
            squares overflow. The state is unchanged in every case.
        """
        h = dtheta if type(dtheta) is np.ndarray and dtheta.dtype == np.float64 else None
        if h is None:
            h = _as_vector("dtheta", dtheta, self._n)
        y = dx if type(dx) is np.ndarray and dx.dtype == np.float64 else None
        if y is None:
            y = _as_vector("dx", dx, self._m)
        if h.shape != (self._n,):
            raise ShapeError("dtheta", f"({self._n},)", h.shape)
        if y.shape != (self._m,):
            raise ShapeError("dx", f"({self._m},)", y.shape)
        s = float(h @ h)
        sy = float(y @ y)
        if not (math.isfinite(s) and math.isfinite(sy)):
            check_finite("dtheta", h)
            check_finite("dx", y)
            raise NonFiniteError(f"dtheta or dx too large (|dtheta|² = {s}, |dx|² = {sy} overflow)")
        if s <= self._dead2:
            return False

        if self._covariance == "plain":
            K = plain_update(self._Pm, h, self._rho, self._d_max, self._pwork)
        elif self._py:
            K = np.array(
                bierman_update_lists(self._Ucols, self._dl, h.tolist(), self._rho, self._d_max)
            )
        else:
            K = bierman_update_array(self._Um, self._dm, h, self._rho, self._d_max, self._work)
        self._K = K
        J = self._J
        e = self._e
        np.dot(J, h, out=e)
        np.subtract(y, e, out=e)
        np.multiply.outer(e, K, out=self._dJ)
        J += self._dJ
        self._steps += 1
        if self._cache:
            self._cache.clear()

        det = self._detector
        if det is not None:
            np.multiply.outer(h, h / s, out=self._Eh)
            self._E += self._Eh
            event = det.observe(self)
            self._N = det.directions
            if event is not None:
                self._events.append(event)
        return True

    def release(self) -> None:
        """Drop the latched redundancy (e.g. after a joint fault); records a release event."""
        if self._detector is None:
            return
        event = self._detector.release(self._steps)
        if event is not None:
            self._events.append(event)
        self._N = np.zeros((self._n, 0))
        self._cache.clear()

    def copy(self) -> JacobianEstimator:
        """An independent deep copy (state, detector and history)."""
        return copy.deepcopy(self)

    # ---------------------------------------------------------------- state
    @property
    def J(self) -> np.ndarray:
        """(m, n) current estimate, read-only; truncated to the latched rank: Ĵ (I − N Nᵀ)."""
        c = self._cache.get("J")
        if c is None:
            N = self._N
            c = self._J - (self._J @ N) @ N.T if N.shape[1] else self._J.copy()
            c = self._cache["J"] = _ro(c)
        return c

    @property
    def P(self) -> np.ndarray:
        """(n, n) covariance, rad⁻² (composed from U, d for "ud")."""
        if self._covariance == "plain":
            return _ro(self._Pm.copy())
        return _ro(ud_compose(self._U_matrix(), self._pivots()))

    @property
    def U(self) -> np.ndarray:
        """(n, n) unit upper-triangular factor of P ("ud" only)."""
        self._need_ud("U")
        return _ro(self._U_matrix())

    @property
    def d(self) -> np.ndarray:
        """(n,) pivots of P = U diag(d) Uᵀ, rad⁻² ("ud" only)."""
        self._need_ud("d")
        return _ro(self._pivots())

    @property
    def gain(self) -> np.ndarray:
        """(n,) gain K of the last accepted update, rad⁻¹ (zeros before the first)."""
        return _ro(np.array(self._K))

    @property
    def information_pivots(self) -> np.ndarray:
        """(n,) 1/d, rad²: the LDLᵀ pivots of the information matrix P⁻¹ ("ud" only)."""
        self._need_ud("information_pivots")
        return _ro(1.0 / self._pivots())

    @property
    def singular_values(self) -> np.ndarray:
        """Singular values of :attr:`J`, descending (cached until the next update)."""
        c = self._cache.get("sv")
        if c is None:
            c = self._cache["sv"] = _ro(np.linalg.svd(self.J, compute_uv=False))
        return c

    @property
    def redundant_directions(self) -> np.ndarray:
        """(n, k) orthonormal joint-space basis of the latched redundancy, k >= 0."""
        return _ro(self._N.copy())

    @property
    def unknown_directions(self) -> np.ndarray:
        """(n, u) directions a detector found never excited (unknown, not spared)."""
        if self._detector is None:
            return _ro(np.zeros((self._n, 0)))
        return _ro(np.array(self._detector.unknown_directions))

    @property
    def rank(self) -> int:
        """n − k: the joint directions the task keeps."""
        return self._n - self._N.shape[1]

    @property
    def detections(self) -> list[DetectionEvent]:
        """Detection and release events, in order (a copy of the list)."""
        return list(self._events)

    @property
    def steps(self) -> int:
        """Accepted updates so far."""
        return self._steps

    @property
    def detector(self) -> Detector | None:
        """The detector object, or None."""
        return self._detector

    @property
    def excitation(self) -> np.ndarray:
        """(n, n) Σ Δθ Δθᵀ / |Δθ|² over accepted updates (accumulated with a detector only)."""
        return _ro(self._E.copy())

    @property
    def rho(self) -> float:
        """Forgetting factor."""
        return self._rho

    @property
    def covariance(self) -> str:
        """``"ud"`` or ``"plain"``."""
        return self._covariance

    @property
    def shape(self) -> tuple[int, int]:
        """(m, n)."""
        return self._m, self._n

    # ----------------------------------------------- detector hooks (internal)
    def _internal_J(self) -> np.ndarray:
        return self._J

    def _excitation(self) -> np.ndarray:
        return self._E

    def _plain_factor(self) -> tuple[np.ndarray, np.ndarray]:
        # The plain P may have lost definiteness (the reason for UD): a detector on it
        # then sees its diagonal, rather than an exception in the middle of update().
        try:
            return ud_factor(0.5 * (self._Pm + self._Pm.T))
        except ConfigurationError:
            return np.eye(self._n), np.maximum(np.abs(np.diag(self._Pm)), 1e-300)

    def _pivots(self) -> np.ndarray:
        if self._covariance == "plain":
            return self._plain_factor()[1]
        if self._py:
            return np.array(self._dl)
        return self._dm.copy()

    def _U_matrix(self) -> np.ndarray:
        if self._covariance == "plain":
            return self._plain_factor()[0]
        if self._py:
            U = np.eye(self._n)
            for j, col in enumerate(self._Ucols):
                U[:j, j] = col
            return U
        return self._Um.copy()

    def _need_ud(self, name: str) -> None:
        if self._covariance != "ud":
            raise ConfigurationError(
                f"{name} exists only for covariance='ud' (this estimator is {self._covariance!r})"
            )

    def __repr__(self) -> str:
        det = self._detector.name if self._detector else None
        return (
            f"JacobianEstimator(m={self._m}, n={self._n}, rho={self._rho}, "
            f"covariance={self._covariance!r}, detector={det!r}, steps={self._steps}, "
            f"rank={self.rank})"
        )
