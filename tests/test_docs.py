"""The API reference builds from the numpydoc docstrings (those tests skip when pdoc is
missing), and every public name has a docstring."""

from __future__ import annotations

import importlib
import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    pytest.importorskip("pdoc", reason="pdoc is not installed (pip install pdoc): API reference not built")
    out = tmp_path_factory.mktemp("api")
    subprocess.run([sys.executable, str(DOCS / "build.py"), str(out)], check=True, timeout=300,
                   cwd=ROOT, capture_output=True)
    return out


def test_reference_has_an_index_and_a_page_per_core_module(built):
    assert (built / "index.html").is_file()
    assert (built / "search.js").is_file()
    for page in ["quaternion", "grids", "symmetry", "plot", "distributions/base", "distributions/bingham"]:
        assert (built / "orienttrack" / f"{page}.html").is_file(), page
    assert not (built / "orienttrack" / "_validation.html").exists()  # private helpers stay out


def test_numpydoc_sections_are_rendered(built):
    text = (built / "orienttrack" / "plot.html").read_text(encoding="utf-8")
    # numpydoc "Parameters" / "Returns" become headed sections, not raw underlined text
    assert re.search(r"<h6[^>]*>Parameters</h6>", text)
    assert re.search(r"<h6[^>]*>Returns</h6>", text)


@pytest.mark.parametrize("module", ["orienttrack.quaternion", "orienttrack.plot", "orienttrack.grids"])
def test_every_public_name_is_documented(built, module):
    mod = importlib.import_module(module)
    page = (built / Path(*module.split("."))).with_suffix(".html").read_text(encoding="utf-8")
    for name in mod.__all__:
        obj = getattr(mod, name)
        if callable(obj):
            assert (obj.__doc__ or "").strip(), f"{module}.{name} has no docstring"
        assert f'id="{name}"' in page, f"{module}.{name} missing from the reference"


def test_guides_are_rendered(built):
    for guide in ["conventions", "api"]:
        text = (built / "guide" / f"{guide}.html").read_text(encoding="utf-8")
        assert "<h1" in text and "<table>" in text, guide


def _public_modules():
    spec = importlib.util.spec_from_file_location("orienttrack_docs_build", DOCS / "build.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.public_modules()


def _undocumented(module_name: str) -> list[str]:
    import inspect

    mod = importlib.import_module(module_name)
    missing = [] if (mod.__doc__ or "").strip() else [f"{module_name} (module docstring)"]
    for name in getattr(mod, "__all__", []):
        obj = getattr(mod, name)
        if (inspect.isclass(obj) or inspect.isfunction(obj)) and not (obj.__doc__ or "").strip():
            missing.append(f"{module_name}.{name}")
        if not inspect.isclass(obj):
            continue
        for attr, value in vars(obj).items():
            if attr.startswith("_"):
                continue
            func = value.fget if isinstance(value, property) else getattr(value, "__func__", value)
            if not inspect.isfunction(func) or (func.__doc__ or "").strip():
                continue
            inherited = any((getattr(getattr(base, attr, None), "__doc__", None) or "").strip()
                            for base in obj.__mro__[1:])
            if not inherited:
                missing.append(f"{module_name}.{name}.{attr}")
    return missing


def test_every_public_name_of_every_module_has_a_docstring():
    missing = [m for name in _public_modules() for m in _undocumented(name)]
    assert not missing, "undocumented public names:\n" + "\n".join(missing)
