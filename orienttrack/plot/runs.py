"""Plots of tracking runs: rotation error and log-likelihood over time (:func:`tracking`)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .. import quaternion as Q
from ..symmetry import symmetric_angle
from .common import LOG_UNIFORM, new_figure


def _as_series(values, name: str, length: int | None = None) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a 1-D series of shape (T,), got shape {arr.shape}")
    if length is not None and arr.shape[0] != length:
        raise ValueError(f"{name} has {arr.shape[0]} frames, expected {length}")
    return arr


def _as_mapping(value, name: str) -> Mapping:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise TypeError(f"{name} must be a mapping from filter name to a per-frame series, "
                        f"got {type(value).__name__}")
    return value


def tracking_errors(estimates, truth, symmetry=None) -> np.ndarray:
    """Per-frame rotation error of an estimated trajectory.

    Parameters
    ----------
    estimates : array_like of shape (T, 4)
        Estimated rotations, scalar-first, either sign.
    truth : array_like of shape (T, 4)
        True rotations.
    symmetry : FiniteSymmetry, ContinuousSymmetry or None
        Object symmetry; errors are then to the nearest symmetric equivalent
        (:func:`orienttrack.symmetry.symmetric_angle`).

    Returns
    -------
    numpy.ndarray of shape (T,)
        Rotation angles in radians, in ``[0, pi]``.
    """
    e = Q.as_quaternion(estimates, "estimates")
    t = Q.as_quaternion(truth, "truth")
    if e.shape != t.shape or e.ndim != 2:
        raise ValueError(f"estimates and truth must both have shape (T, 4), got {e.shape} and {t.shape}")
    if symmetry is None:
        return Q.angle(e, t)
    return symmetric_angle(e, t, symmetry)


def tracking(errors=None, log_likelihoods=None, *, posteriors=None, estimates=None, truth=None,
             symmetry=None, times=None, degrees: bool = True, uniform_reference: bool = True,
             title: str | None = None, figsize=None):
    """Rotation error and log-likelihood of the truth over time, one line per filter.

    Give per-filter series directly, or let them be computed from the truth:

    * ``errors`` / ``log_likelihoods``: ``{name: (T,) array}`` (errors in radians);
    * ``estimates`` with ``truth``: errors of ``{name: (T, 4) estimates}``;
    * ``posteriors`` with ``truth``: ``{name: sequence of T distributions}``; the error is
      that of each posterior's mode and the log-likelihood is ``log_prob(truth[t])``.

    Series given explicitly take precedence over computed ones for the same name.

    Parameters
    ----------
    errors, log_likelihoods, posteriors, estimates : mapping, optional
        Keyed by filter name, as above.
    truth : array_like of shape (T, 4), optional
        True rotations, scalar-first.
    symmetry : FiniteSymmetry, ContinuousSymmetry or None
        Object symmetry for the computed errors (:func:`tracking_errors`).
    times : array_like of shape (T,), optional
        x-axis values (default frame index ``0..T-1``).
    degrees : bool
        Plot errors in degrees (default) instead of radians.
    uniform_reference : bool
        Draw the uniform density's log-likelihood ``-log(pi^2) = -2.29`` as a dashed line.
    title : str, optional
        Figure title.
    figsize : tuple of float, optional
        Figure size in inches.

    Returns
    -------
    matplotlib.figure.Figure
        One axes for errors and/or one for log-likelihoods (shared x). Lines carry gids
        ``"error:<name>"`` and ``"loglik:<name>"``; their y data are the plotted values.

    Raises
    ------
    TypeError, ValueError
        If nothing is given to plot, inputs are not mappings, series lengths disagree,
        or ``posteriors`` / ``estimates`` are given without ``truth``.
    """
    errs = {str(k): _as_series(v, f"errors[{k!r}]") for k, v in _as_mapping(errors, "errors").items()}
    lls = {str(k): _as_series(v, f"log_likelihoods[{k!r}]")
           for k, v in _as_mapping(log_likelihoods, "log_likelihoods").items()}
    posteriors = _as_mapping(posteriors, "posteriors")
    estimates = _as_mapping(estimates, "estimates")
    if (posteriors or estimates) and truth is None:
        raise ValueError("posteriors and estimates need truth to compute errors")
    if truth is not None:
        truth_q = Q.as_quaternion(truth, "truth")
        if truth_q.ndim != 2:
            raise ValueError(f"truth must have shape (T, 4), got {truth_q.shape}")
        for name, est in estimates.items():
            errs.setdefault(str(name), tracking_errors(est, truth_q, symmetry))
        for name, seq in posteriors.items():
            if not isinstance(seq, Sequence) or len(seq) != len(truth_q):
                raise ValueError(f"posteriors[{name!r}] must be a sequence of {len(truth_q)} distributions")
            modes = np.stack([Q.as_quaternion(d.mode(), "mode") for d in seq])
            errs.setdefault(str(name), tracking_errors(modes, truth_q, symmetry))
            lls.setdefault(str(name), np.array([float(d.log_prob(t)) for d, t in zip(seq, truth_q)]))
    if not errs and not lls:
        raise TypeError("nothing to plot: give errors, log_likelihoods, or posteriors/estimates with truth")
    lengths = {len(v) for v in list(errs.values()) + list(lls.values())}
    if len(lengths) != 1:
        raise ValueError(f"all series must have the same number of frames, got lengths {sorted(lengths)}")
    (n,) = lengths
    x = np.arange(n) if times is None else _as_series(times, "times", n)
    rows = [kind for kind, data in (("error", errs), ("loglik", lls)) if data]
    fig = new_figure(figsize or (10.0, 2.8 * len(rows) + 0.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(rows), 1, sharex=True, squeeze=False)[:, 0])
    names = list(dict.fromkeys(list(errs) + list(lls)))
    # ten colours, then the same colours dashed and dash-dotted: no two lines look alike
    styles = {name: {"color": f"C{i % 10}", "ls": ("-", "--", "-.")[(i // 10) % 3]} for i, name in enumerate(names)}
    for axis, kind in zip(axes, rows):
        if kind == "error":
            for name, e in errs.items():
                axis.plot(x, np.degrees(e) if degrees else e, **styles[name], lw=1.4,
                          label=name, gid=f"error:{name}")
            axis.set_ylabel("rotation error (deg)" if degrees else "rotation error (rad)")
            axis.set_ylim(bottom=0)
        else:
            for name, ll in lls.items():
                axis.plot(x, ll, **styles[name], lw=1.4, label=name, gid=f"loglik:{name}")
            if uniform_reference:
                axis.axhline(LOG_UNIFORM, color="0.5", ls="--", lw=1.0, gid="uniform",
                             label="uniform (-2.29)")
            axis.set_ylabel("log-likelihood of truth")
        axis.grid(True, alpha=0.3)
        # beside the axes, so that the legend never hides a line
        axis.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    axes[-1].set_xlabel("frame" if times is None else "time")
    if title:
        fig.suptitle(title)
    return fig
