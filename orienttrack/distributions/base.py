"""The interface shared by every orientation distribution, and its serialisation.

Every distribution in orienttrack is a probability density over rotations, taken with
respect to the rotation measure of total volume ``pi**2`` (the half 3-sphere), so that the
uniform density is ``1/pi**2`` (log ``-2.2895``). Quaternions are scalar-first and ``q``
and ``-q`` always get the same density.

Serialisation is one mechanism for every kind: a distribution describes itself by
:meth:`Distribution._state`, a dict of arrays, numbers, strings, nested distributions and
lists of distributions. :meth:`Distribution.to_dict` turns that into plain JSON types;
:meth:`Distribution.save` writes the arrays as ``.npz`` entries next to a JSON header
(never pickle).
"""

from __future__ import annotations

import json
import math
from abc import ABC, abstractmethod
from pathlib import Path

import numpy as np

from .. import quaternion as Q
from .._files import atomic_write, parse_json, read_npz
from .._validation import as_finite_array
from ..errors import FormatError
from . import algebra

__all__ = [
    "Distribution",
    "FormatError",
    "LOG_UNIFORM_DENSITY",
    "UNIFORM_DENSITY",
    "MAX_NESTING",
    "register",
    "from_dict",
    "load",
]

#: Density of the uniform distribution w.r.t. the volume-pi^2 rotation measure.
UNIFORM_DENSITY = 1.0 / math.pi**2
#: Its logarithm, ``-log(pi^2) = -2.2894597...``.
LOG_UNIFORM_DENSITY = -math.log(math.pi**2)

_REGISTRY: dict[str, type] = {}
_FORMAT_VERSION = 1


def register(cls):
    """Class decorator: make ``cls`` reconstructible by :func:`from_dict` under ``cls.kind``."""
    _REGISTRY[cls.kind] = cls
    return cls


class Distribution(ABC):
    """A probability distribution over 3-D rotations.

    Subclasses implement :meth:`log_prob`, :meth:`sample`, :meth:`mode`, :meth:`rotate`,
    :meth:`tempered`, :meth:`_state` and :meth:`_from_state`. :meth:`compose` and
    :meth:`multiply` are not overridden: they dispatch on the pair of kinds through the
    registry of :mod:`orienttrack.distributions.algebra`, where each kind registers its
    rules in its own module.
    """

    #: Name under which the kind is serialised.
    kind: str = "distribution"

    # ------------------------------------------------------------------ density
    @abstractmethod
    def log_prob(self, q) -> np.ndarray:
        """Log density at rotations ``q``.

        Parameters
        ----------
        q : array_like of shape (..., 4) or scipy Rotation
            Unit quaternions (scalar-first, either sign).

        Returns
        -------
        numpy.ndarray of shape (...)
            Log density w.r.t. the volume-``pi**2`` rotation measure.
        """

    def prob(self, q) -> np.ndarray:
        """Density at ``q`` (shape ``(...)``), w.r.t. the volume-``pi**2`` measure."""
        return np.exp(self.log_prob(q))

    def log_prob_unit(self, q: np.ndarray) -> np.ndarray:
        """:meth:`log_prob` at unit quaternions the library produced itself (internal API).

        ``q`` is a C-contiguous float64 (n, 4) array, unit to rounding (a filter's own
        particles, say); returns (n,). Kinds whose :meth:`log_prob` spends a full pass
        validating and rescaling its input override this to skip that pass; the default
        is :meth:`log_prob`.
        """
        return self.log_prob(q)

    # ----------------------------------------------------------------- sampling
    @abstractmethod
    def sample(self, n, rng=None) -> np.ndarray:
        """Draw ``n`` independent rotations.

        Parameters
        ----------
        n : int
            Number of samples.
        rng : None, int or numpy.random.Generator

        Returns
        -------
        numpy.ndarray of shape (n, 4)
            Canonical-sign unit quaternions.
        """

    @abstractmethod
    def mode(self) -> np.ndarray:
        """The most probable rotation, shape ``(4,)``, canonical sign."""

    # --------------------------------------------------------------- transforms
    @abstractmethod
    def rotate(self, left=None, right=None) -> "Distribution":
        """Exact pushforward under ``q -> left ⊗ q ⊗ right``.

        Parameters
        ----------
        left, right : array_like of shape (4,) or Rotation, optional
            Fixed rotations; ``None`` is the identity.
        """

    def compose(self, other: "Distribution", *, rng=None, tol: float = 1e-8,
                match_noise: bool = True) -> "Distribution":
        """Distribution of ``q_a ⊗ q_b`` for independent ``q_a ~ self``, ``q_b ~ other``.

        The result comes from the rule registered for the pair of kinds in
        :mod:`orienttrack.distributions.algebra`: exact for two Binghams (moment-matched),
        componentwise for mixtures, on the grid for a histogram (either side), one draw per
        particle for particles (either side), ``Uniform()`` with a uniform operand.

        Parameters
        ----------
        other : Distribution
        rng : None, int or numpy.random.Generator
            Randomness for a result made of samples (particles); unused otherwise.
        tol : float
            Relative truncation in ``(0, 1)`` of a grid histogram's transition kernel
            (:func:`~orienttrack.distributions.diffusion_kernel.diffusion_kernel`); unused otherwise.
        match_noise : bool
            Whether a grid histogram replaces isotropic noise about the identity that its
            grid does not resolve by its grid-matched noise
            (:func:`~orienttrack.distributions.grid_noise.grid_matched_noise`); unused otherwise.

        Raises
        ------
        TypeError
            If ``other`` is not a Distribution or no rule covers the pair.
        """
        if not isinstance(other, Distribution):
            raise TypeError(f"other must be a Distribution, got {type(other).__name__}")
        options = algebra.ComposeOptions(rng=rng, tol=tol, match_noise=match_noise)
        return algebra.compose(self, other, options)

    def multiply(self, other: "Distribution") -> "Distribution":
        """Normalised pointwise product of densities (Bayes' rule with ``other`` as likelihood).

        The rule registered for the pair of kinds in :mod:`orienttrack.distributions.algebra`:
        exact for Binghams (the exponent matrices add) and Bingham mixtures (components
        reweighted by their evidence), evaluated on the grid of a histogram operand, a
        reweighting of particles, and the other operand unchanged for a uniform one.

        Raises
        ------
        TypeError
            If ``other`` is not a Distribution or no rule covers the pair.
        """
        if not isinstance(other, Distribution):
            raise TypeError(f"other must be a Distribution, got {type(other).__name__}")
        return algebra.multiply(self, other)

    @abstractmethod
    def tempered(self, power) -> "Distribution":
        """The density raised to ``power`` and renormalised, ``p(q)^power / ∫ p^power``.

        Each kind documents how exact its tempering is (exact for Binghams and the uniform,
        on the vertices for a grid histogram, by scaling the cloud about its mean for particles,
        componentwise for mixtures).

        Parameters
        ----------
        power : float
            Finite and ``> 0``; ``1`` returns ``self``.
        """

    @abstractmethod
    def scatter(self) -> np.ndarray:
        """Second-moment matrix ``E[q qᵀ]``, shape (4, 4), symmetric with trace 1."""

    def mean(self) -> np.ndarray:
        """Mean rotation: the principal eigenvector of :meth:`scatter`, shape (4,), canonical sign.

        For a Bingham this is its mode; the uniform distribution has no preferred axis
        (any unit vector is principal) and returns the identity by convention.
        """
        S = np.asarray(self.scatter(), dtype=float)
        return Q.canonical(np.linalg.eigh(0.5 * (S + S.T))[1][:, -1])

    def bingham_terms(self):
        """This density as a mixture of Bingham terms, when it is one.

        Returns
        -------
        tuple (log_weights, exponents) or None
            ``log_weights`` (K,) and exponent matrices ``A_k`` (K, 4, 4) with
            ``p(q) = Σ_k exp(log_weights_k) p_k(q)``, ``p_k ∝ exp(qᵀ A_k q)`` (Binghams,
            mixtures of Binghams and the uniform, ``A = 0``); ``None`` for other kinds.
            Filters that work with Binghams use this instead of asking for a type.
        """
        return None

    def to_histogram(self, grid, k: int = 4):
        """This density tabulated on ``grid`` as a :class:`GridHistogram` (values = density at vertices)."""
        return algebra.tabulate(self, grid, k)

    # ------------------------------------------------------------ serialisation
    @abstractmethod
    def _state(self) -> dict:
        """Constructor arguments as arrays, numbers, strings and distributions."""

    @classmethod
    @abstractmethod
    def _from_state(cls, state: dict) -> "Distribution":
        """Rebuild from the output of :meth:`_state`."""

    def to_dict(self) -> dict:
        """A JSON-safe dict (lists, floats, strings) describing this distribution exactly."""
        return {"kind": self.kind, "version": _FORMAT_VERSION, "state": _encode(self._state(), None)}

    @staticmethod
    def from_dict(data: dict) -> "Distribution":
        """Rebuild any distribution from :meth:`to_dict` output (exactly; see :func:`from_dict`)."""
        return from_dict(data)

    def save(self, path) -> Path:
        """Write to ``path`` (``.npz``: arrays as entries, structure as JSON; no pickle).

        ``.npz`` is appended when ``path`` has another suffix. The file is written to a
        temporary name and renamed into place, so a reader never sees a partial file.
        Returns the path written.
        """
        path = Path(path)
        path = path if path.suffix == ".npz" else path.with_name(path.name + ".npz")
        arrays: dict[str, np.ndarray] = {}
        header = {"kind": self.kind, "version": _FORMAT_VERSION, "state": _encode(self._state(), arrays)}

        def write(tmp):
            with open(tmp, "wb") as fh:
                np.savez(fh, __header__=np.array(json.dumps(header)), **arrays)

        return atomic_write(path, write)

    @staticmethod
    def load(path) -> "Distribution":
        """Read a distribution written by :meth:`save` (exactly; see :func:`load`).

        Raises :class:`~orienttrack.FormatError` for a corrupt or malformed file.
        """
        return load(path)

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


def _encode(value, arrays: dict | None):
    if isinstance(value, Distribution):
        return {"__distribution__": value.kind, "state": _encode(value._state(), arrays)}
    if isinstance(value, dict):
        return {str(k): _encode(v, arrays) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_encode(v, arrays) for v in value]
    if isinstance(value, np.ndarray):
        if arrays is None:
            return {"__array__": value.tolist(), "dtype": str(value.dtype)}
        key = f"a{len(arrays)}"
        arrays[key] = value
        return {"__npz__": key}
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    return value


#: Deepest nesting of distributions, dicts and lists a file may hold (each mixture inside a
#: mixture adds three levels: the distribution, its state dict and its component list).
MAX_NESTING = 100
#: numpy dtype kinds a stored array may have: bool, signed and unsigned integers, floats.
_ARRAY_KINDS = "biuf"


def _decode(value, arrays, depth: int = 0):
    if depth > MAX_NESTING:
        raise ValueError(f"nesting deeper than {MAX_NESTING} levels")
    if isinstance(value, dict):
        if "__distribution__" in value:
            cls = _lookup(value["__distribution__"])
            if "state" not in value:
                raise ValueError(f"nested {value['__distribution__']!r} has no 'state'")
            return cls._from_state(_decode(value["state"], arrays, depth + 1))
        if "__array__" in value:
            dtype = np.dtype(value.get("dtype", "float64"))
            if dtype.kind not in _ARRAY_KINDS:
                raise ValueError(f"array of dtype {dtype} is not allowed")
            return np.asarray(value["__array__"], dtype=dtype)
        if "__npz__" in value:
            key = value["__npz__"]
            if arrays is None or key not in arrays:
                raise ValueError(f"array entry {key!r} is missing")
            arr = arrays[key]
            if arr.dtype.kind not in _ARRAY_KINDS:
                raise ValueError(f"array entry {key!r} has dtype {arr.dtype}, which is not allowed")
            return arr
        return {k: _decode(v, arrays, depth + 1) for k, v in value.items()}
    if isinstance(value, list):
        return [_decode(v, arrays, depth + 1) for v in value]
    return value


def _lookup(kind) -> type:
    # every kind is registered by the package's __init__, which runs before this module
    try:
        return _REGISTRY[kind]
    except (KeyError, TypeError):
        raise ValueError(f"unknown distribution kind {kind!r}; known: {sorted(_REGISTRY)}") from None


# What a malformed state can raise inside a ``_from_state``: each becomes a FormatError.
_STATE_ERRORS = (KeyError, IndexError, TypeError, ValueError, AttributeError, RecursionError)


def _rebuild(header, arrays, source) -> Distribution:
    """The distribution described by a decoded header, or a :class:`FormatError` naming ``source``."""
    if not isinstance(header, dict) or "kind" not in header or "state" not in header:
        raise FormatError(source, "not an orienttrack distribution (no 'kind' and 'state')")
    version = header.get("version", _FORMAT_VERSION)
    if not isinstance(version, int) or isinstance(version, bool) or version > _FORMAT_VERSION:
        raise FormatError(source, f"format version {version!r} is not supported (this library reads {_FORMAT_VERSION})")
    try:
        cls = _lookup(header["kind"])
        return cls._from_state(_decode(header["state"], arrays, 1))
    except FormatError as exc:
        raise FormatError(source, exc.problem) from None
    except _STATE_ERRORS as exc:
        what = f"missing entry {exc}" if isinstance(exc, KeyError) else str(exc) or type(exc).__name__
        if isinstance(exc, RecursionError):
            what = f"nesting deeper than {MAX_NESTING} levels"
        raise FormatError(source, f"invalid {header.get('kind')!r} state: {what}") from None


def from_dict(data: dict) -> Distribution:
    """Rebuild a distribution from :meth:`Distribution.to_dict` output.

    The stored arrays are validated and kept exactly (no renormalisation), so
    ``from_dict(d.to_dict())`` reproduces ``d`` bit for bit.

    Raises
    ------
    FormatError
        If ``data`` does not describe a valid distribution (the message says what is wrong).
    """
    return _rebuild(data, None, "dict")


def load(path) -> Distribution:
    """Read a distribution written by :meth:`Distribution.save`.

    The file is an ``.npz`` archive read with ``allow_pickle=False`` (hostile files cannot
    run code); arrays are validated and kept exactly, so ``load(d.save(p))`` reproduces
    ``d`` bit for bit. Sizes are checked against the arrays present before anything large is
    built (a histogram naming a library grid must carry as many values as that grid has
    vertices).

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    FormatError
        If the file is not a valid distribution file: not an ``.npz`` archive, truncated,
        without header, with a malformed or too deeply nested header, an unknown kind, or
        arrays that do not fit the state they belong to.
    """
    path = Path(path)
    arrays = read_npz(path)
    if "__header__" not in arrays:
        raise FormatError(path, "no '__header__' entry (not written by Distribution.save)")
    header = parse_json(arrays.pop("__header__"), path, "'__header__'")
    return _rebuild(header, arrays, path)


def as_rotation_or_identity(r, name: str) -> np.ndarray:
    """A single unit quaternion ``(4,)`` from ``r`` (``None`` -> identity)."""
    if r is None:
        return Q.identity()
    q = Q.as_quaternion(r, name)
    if q.shape != (4,):
        raise ValueError(f"{name} must be a single rotation of shape (4,), got {q.shape}")
    return q


#: Largest ``|Σ p - 1|`` a stored probability vector may show (saved ones are normalised).
STORED_SUM_TOLERANCE = 1e-9


def restored_probabilities(p, name: str, n: int) -> np.ndarray:
    """A stored probability vector of shape ``(n,)``, validated and returned bit for bit.

    Raises
    ------
    TypeError, ValueError
        If it is not real, finite, of shape ``(n,)``, non-negative and summing to 1 within
        :data:`STORED_SUM_TOLERANCE`.
    """
    arr = as_finite_array(p, name)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    if np.any(arr < 0):
        raise ValueError(f"{name} must be non-negative")
    total = float(arr.sum())
    if not abs(total - 1.0) <= STORED_SUM_TOLERANCE:
        raise ValueError(f"{name} must sum to 1 as saved, got a sum of {total!r}")
    return np.array(arr)
