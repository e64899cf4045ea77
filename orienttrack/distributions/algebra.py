"""The algebra between distribution kinds: one registry for ``compose``, ``multiply`` and the evidence.

Every binary operation between two distributions is looked up here by the pair of their
types; no distribution class knows about another. A kind contributes its operations by
registering rules in its own module::

    @algebra.rule("compose", Bingham, Bingham)
    def _compose_binghams(a, b, options): ...

Operations
----------
``compose``
    ``compose(a, b)`` is the law of ``q_a ⊗ q_b`` for independent ``q_a ~ a``, ``q_b ~ b``.
    Rules receive the :class:`ComposeOptions` of the call (one set of keywords for every
    kind: ``rng``, ``tol``, ``match_noise``; each rule uses those that apply to it).
``multiply``
    The normalised pointwise product of densities (Bayes' rule).
``log_evidence``
    ``log ∫ p_a p_b dμ`` over rotations (volume-``pi**2`` measure), where it has a closed
    form; a mixture's product needs it to reweight its components.

Besides the pairs, one unary hook: :func:`tabulate` (any distribution on a grid, behind
:meth:`Distribution.to_histogram`), registered by the histogram module with
:func:`tabulator`, so that no kind imports another.

Resolution
----------
A rule ``(L, R)`` matches ``(a, b)`` when ``isinstance(a, L)`` and ``isinstance(b, R)``.
Among the matching rules the one of highest *level* wins, then the most specific (the
smallest sum of the two types' positions in the operands' method resolution orders), then
the one more specific in the left operand. The levels say how a kind takes part in the
algebra:

* :data:`ABSORBING` (3): the uniform distribution, which absorbs ``compose`` and is the
  identity of ``multiply``;
* :data:`POINTWISE` (2): kinds that represent any partner pointwise on their own support
  (grid histograms, particles);
* :data:`COMPONENTWISE` (1): mixtures, which distribute an operation over their components;
* :data:`EXACT` (0): closed-form pairs (Bingham with Bingham).

Resolved rules are cached per pair of types (the cache is cleared by every registration).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Callable

__all__ = [
    "ABSORBING",
    "COMPONENTWISE",
    "EXACT",
    "POINTWISE",
    "ComposeOptions",
    "compose",
    "log_evidence",
    "multiply",
    "resolve",
    "rule",
    "rules",
    "unregister",
    "check_power",
    "tabulate",
    "tabulator",
]

EXACT = 0
COMPONENTWISE = 1
POINTWISE = 2
ABSORBING = 3

OPERATIONS = ("compose", "multiply", "log_evidence")


@dataclass(frozen=True)
class ComposeOptions:
    """The keywords of :meth:`Distribution.compose <orienttrack.distributions.Distribution.compose>`.

    Attributes
    ----------
    rng : None, int or numpy.random.Generator
        Randomness for results made of samples (particles); unused by deterministic rules.
    tol : float
        Relative truncation, in ``(0, 1)``, of the transition kernel of a grid histogram
        (see :func:`~orienttrack.distributions.diffusion_kernel.diffusion_kernel`).
    match_noise : bool
        Whether a grid histogram replaces isotropic noise about the identity that its grid
        does not resolve by its grid-matched noise
        (:func:`~orienttrack.distributions.grid_noise.grid_matched_noise`).
    """

    rng: object = None
    tol: float = 1e-8
    match_noise: bool = True

    def __post_init__(self):
        if isinstance(self.tol, bool):
            raise TypeError("tol must be a real number, got bool")
        try:
            tol = float(self.tol)
        except (TypeError, ValueError):
            raise TypeError(f"tol must be a real number, got {type(self.tol).__name__}") from None
        if not (math.isfinite(tol) and 0.0 < tol < 1.0):
            raise ValueError(f"tol must lie in (0, 1), got {self.tol}")
        object.__setattr__(self, "tol", tol)
        if not isinstance(self.match_noise, bool):
            raise TypeError(f"match_noise must be a bool, got {type(self.match_noise).__name__}")


@dataclass(frozen=True)
class _Rule:
    left: type
    right: type
    level: int
    func: Callable


_RULES: dict[str, dict[tuple[type, type], _Rule]] = {op: {} for op in OPERATIONS}
_RESOLVED: dict[tuple[str, type, type], _Rule | None] = {}


def _check_operation(operation: str) -> None:
    if operation not in _RULES:
        raise ValueError(f"operation must be one of {OPERATIONS}, got {operation!r}")


def rule(operation: str, left: type, right: type, level: int = EXACT):
    """Decorator registering ``func(a, b[, options])`` for ``operation`` on ``(left, right)``.

    Parameters
    ----------
    operation : {"compose", "multiply", "log_evidence"}
    left, right : type
        Operand types (subclasses match too).
    level : int
        :data:`EXACT`, :data:`COMPONENTWISE`, :data:`POINTWISE` or :data:`ABSORBING`.

    Notes
    -----
    ``compose`` rules are called as ``func(a, b, options)`` with a :class:`ComposeOptions`;
    ``multiply`` and ``log_evidence`` rules as ``func(a, b)``. Registering a pair again
    replaces its rule.
    """
    _check_operation(operation)
    if not (isinstance(left, type) and isinstance(right, type)):
        raise TypeError("left and right must be types")
    if level not in (EXACT, COMPONENTWISE, POINTWISE, ABSORBING):
        raise ValueError(f"level must be EXACT, COMPONENTWISE, POINTWISE or ABSORBING, got {level!r}")

    def decorate(func):
        _RULES[operation][(left, right)] = _Rule(left, right, level, func)
        _RESOLVED.clear()
        return func

    return decorate


def unregister(operation: str, left: type, right: type) -> bool:
    """Remove the rule registered for ``operation`` on exactly ``(left, right)``.

    Rules of other pairs (those of base classes that matched the pair too) stay registered,
    and the next dispatch resolves again.

    Returns
    -------
    bool
        Whether a rule was registered for the pair.
    """
    _check_operation(operation)
    removed = _RULES[operation].pop((left, right), None) is not None
    _RESOLVED.clear()
    return removed


def rules(operation: str) -> list[tuple[type, type, int]]:
    """The registered ``(left, right, level)`` triples of ``operation``."""
    _check_operation(operation)
    return [(r.left, r.right, r.level) for r in _RULES[operation].values()]


def resolve(operation: str, left: type, right: type) -> Callable | None:
    """The rule function that ``operation`` uses for operands of types ``left`` and ``right``.

    Returns ``None`` when no registered rule matches.
    """
    _check_operation(operation)
    key = (operation, left, right)
    if key not in _RESOLVED:
        _RESOLVED[key] = _best(operation, left, right)
    found = _RESOLVED[key]
    return None if found is None else found.func


def _best(operation: str, left: type, right: type) -> _Rule | None:
    mro_l, mro_r = left.__mro__, right.__mro__
    best, best_key = None, None
    for r in _RULES[operation].values():
        if r.left in mro_l and r.right in mro_r:
            dl, dr = mro_l.index(r.left), mro_r.index(r.right)
            key = (-r.level, dl + dr, dl)
            if best_key is None or key < best_key:
                best, best_key = r, key
    return best


def _rule_for(operation: str, a, b) -> Callable:
    """The rule function of ``operation`` for the operands ``a`` and ``b``.

    Raises
    ------
    TypeError
        If no rule covers the pair.
    """
    func = resolve(operation, type(a), type(b))
    if func is None:
        raise TypeError(f"{operation} is not defined for {type(a).__name__} with {type(b).__name__}")
    return func


def compose(a, b, options: ComposeOptions | None = None):
    """Law of ``q_a ⊗ q_b`` for independent ``q_a ~ a``, ``q_b ~ b`` (the registered rule).

    Raises
    ------
    TypeError
        If no rule covers the pair.
    """
    return _rule_for("compose", a, b)(a, b, ComposeOptions() if options is None else options)


def multiply(a, b):
    """Normalised product of the densities of ``a`` and ``b`` (the registered rule).

    Raises
    ------
    TypeError
        If no rule covers the pair.
    """
    return _rule_for("multiply", a, b)(a, b)


def log_evidence(a, b) -> float:
    """``log ∫ p_a(q) p_b(q) dμ(q)`` over rotations (volume-``pi**2`` measure).

    Raises
    ------
    TypeError
        If the pair has no closed-form rule.
    """
    func = resolve("log_evidence", type(a), type(b))
    if func is None:
        raise TypeError(
            f"the evidence of {type(a).__name__} with {type(b).__name__} has no closed form here"
        )
    return float(func(a, b))


_TABULATOR: list[Callable] = []


def tabulator(func):
    """Decorator registering ``func(distribution, grid, k)``, the tabulation behind :func:`tabulate`."""
    _TABULATOR[:] = [func]
    return func


def tabulate(distribution, grid, k: int = 4):
    """``distribution`` tabulated on ``grid`` as a grid histogram (the registered tabulator)."""
    if not _TABULATOR:
        raise TypeError("no tabulator is registered (import orienttrack.distributions)")
    return _TABULATOR[0](distribution, grid, k)


def check_power(power) -> float:
    """``power`` as a float, validated for :meth:`Distribution.tempered`: finite and ``> 0``.

    Raises
    ------
    TypeError
        If ``power`` is not a real number.
    ValueError
        If it is not finite and positive.
    """
    if isinstance(power, bool) or not isinstance(power, numbers.Real):
        raise TypeError(f"power must be a real number, got {type(power).__name__}")
    p = float(power)
    if not (math.isfinite(p) and p > 0.0):
        raise ValueError(f"power must be finite and > 0, got {power}")
    return p
