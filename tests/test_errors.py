"""The library's exceptions: the guard of the optional heavy dependencies."""

import subprocess
import sys

import pytest

from orienttrack.errors import MissingDependencyError, missing_dependency

# torch, gtsam and matplotlib fail to import as in an installation without them
_BLOCK = """
import importlib.abc, sys
class _Missing(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.partition('.')[0] in ('torch', 'gtsam', 'matplotlib'):
            raise ModuleNotFoundError(f'No module named {name!r}', name=name)
sys.meta_path.insert(0, _Missing())
"""


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", _BLOCK + code], capture_output=True, text=True, timeout=300)


def test_the_guard_names_the_missing_package_and_what_needs_it():
    with pytest.raises(MissingDependencyError, match=r"the figures needs matplotlib, which is not installed "
                                                     r"\(pip install matplotlib\)") as info:
        with missing_dependency("the figures"):
            raise ModuleNotFoundError("No module named 'matplotlib.pyplot'", name="matplotlib.pyplot")
    assert info.value.package == "matplotlib" and isinstance(info.value, ImportError)
    # any other import failure is not hidden
    with pytest.raises(ModuleNotFoundError, match="nothing_here"):
        with missing_dependency("the figures"):
            import nothing_here  # noqa: F401


def test_the_package_boundaries_name_a_missing_torch():
    out = _run(
        "from orienttrack import data, learn\n"
        "from orienttrack.errors import MissingDependencyError\n"
        "for get in (lambda: learn.IsotropicBinghamRegression, lambda: data.PoseNet, lambda: data.torch_threads):\n"
        "    try:\n"
        "        get()\n"
        "    except MissingDependencyError as exc:\n"
        "        print(exc)\n")
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    assert lines == ["orienttrack.learn.IsotropicBinghamRegression needs torch, which is not installed (pip install torch)",
                     "orienttrack.data.PoseNet needs torch, which is not installed (pip install torch)",
                     "orienttrack.data.torch_threads needs torch, which is not installed (pip install torch)"]


def test_the_command_reports_a_missing_torch_before_any_work(tmp_path):
    out = _run("from orienttrack import cli\n"
               f"sys.exit(cli.main(['reproduce', '--tiny', '--out', {str(tmp_path / 'rep')!r}]))\n")
    assert out.returncode == 2, out.stderr
    assert "needs torch, which is not installed (pip install torch)" in out.stderr
    assert not (tmp_path / "rep").exists()
