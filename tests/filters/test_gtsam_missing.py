"""Without gtsam the smoothers and the quaternion conversions raise the library's guard error."""

import sys

import numpy as np
import pytest

from orienttrack import quaternion as Q
from orienttrack.errors import MissingDependencyError
from orienttrack.filters import GtsamSmoother
from orienttrack.filters.gtsam_fixed_lag import FixedLagSmoother


@pytest.fixture
def no_gtsam(monkeypatch):
    """``import gtsam`` fails as in an installation without it (a None entry in sys.modules)."""
    for name in [m for m in sys.modules if m == "gtsam" or m.startswith("gtsam.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "gtsam", None)
    with pytest.raises(ModuleNotFoundError):
        import gtsam  # noqa: F401


@pytest.mark.parametrize("build, purpose", [
    (lambda: GtsamSmoother(), "orienttrack.filters.GtsamSmoother"),
    (lambda: FixedLagSmoother(0.01, 0.001), "orienttrack.filters.gtsam_fixed_lag.FixedLagSmoother"),
    (lambda: Q.to_gtsam(Q.identity()), "orienttrack.quaternion.to_gtsam"),
    (lambda: Q.from_gtsam([]), "orienttrack.quaternion.from_gtsam"),
], ids=["GtsamSmoother", "FixedLagSmoother", "to_gtsam", "from_gtsam"])
def test_a_missing_gtsam_names_the_package_and_what_needs_it(no_gtsam, build, purpose):
    with pytest.raises(MissingDependencyError) as info:
        build()
    assert str(info.value) == f"{purpose} needs gtsam, which is not installed (pip install gtsam)"
    assert info.value.package == "gtsam" and isinstance(info.value, ImportError)


def test_the_guard_hides_no_other_import_failure(monkeypatch):
    # a broken gtsam installation (a missing submodule of another package) keeps its own error
    import builtins

    real_import = builtins.__import__

    def broken(name, *args, **kwargs):
        if name == "gtsam":
            raise ModuleNotFoundError("No module named 'boost_python'", name="boost_python")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", broken)
    with pytest.raises(ModuleNotFoundError, match="boost_python") as info:
        GtsamSmoother()
    assert not isinstance(info.value, MissingDependencyError)
    np.testing.assert_array_equal(Q.identity(), [1.0, 0.0, 0.0, 0.0])  # everything else imports as usual
