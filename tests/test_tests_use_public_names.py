"""The tests check behaviour through public (or documented internal) names only.

A private name (one leading underscore) of orienttrack may change in any refactor, so no test
reaches one: no ``from orienttrack... import _name``, no ``module._name`` attribute, and the
private kernel package ``orienttrack._kernels`` only from its own tests in ``tests/_kernels``
(which compare the kernels, through their documented names, with references).
"""

import ast
from pathlib import Path

TESTS = Path(__file__).resolve().parent

#: Private attributes of other libraries that tests read, with the reason.
THIRD_PARTY = {
    "_actions": "argparse keeps a parser's sub-commands there (tests/test_cli.py)",
    "_offsets3d": "matplotlib keeps a 3-D scatter's positions there (tests/test_plot.py)",
}


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def _private_module(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "orienttrack":
        return None
    return next((p for p in parts[1:] if _private(p)), None)


def private_uses(path: Path) -> list[str]:
    """``folder/file:line: what`` for every private name of orienttrack that the test file ``path`` uses."""
    tree = ast.parse(path.read_text(), str(path))
    in_kernel_tests = path.parent.name == "_kernels"
    where = f"{path.parent.name}/{path.name}"
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "orienttrack":
            modules = [node.module]
            found += [f"{where}:{node.lineno}: imports {a.name} from {node.module}" for a in node.names
                      if _private(a.name) and not (a.name == "_kernels" and in_kernel_tests)]
        elif isinstance(node, ast.Import):
            modules = [a.name for a in node.names]
        elif isinstance(node, ast.Attribute) and _private(node.attr) and node.attr not in THIRD_PARTY:
            found.append(f"{where}:{node.lineno}: reads .{node.attr} of {ast.unparse(node.value)}")
            continue
        else:
            continue
        for m in modules:
            part = _private_module(m)
            if part is not None and not (part == "_kernels" and in_kernel_tests):
                found.append(f"{where}:{node.lineno}: imports the private module {m}")
    return found


def test_no_test_uses_a_private_name_of_orienttrack():
    uses = [u for f in sorted(TESTS.rglob("*.py")) for u in private_uses(f)]
    assert uses == []


def test_the_check_sees_each_kind_of_private_use(tmp_path):
    code = ("from orienttrack.grids.construction import _cells_600\n"
            "from orienttrack import _memo\n"
            "import orienttrack._kernels.bingham\n"
            "from orienttrack._kernels import particles\n"
            "from orienttrack.grids import construction\n"
            "construction._sphere_mesh(0)\n"
            "construction.sphere_mesh(0).__len__\n")
    for folder in ("distributions", "_kernels"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "test_sample.py").write_text(code)
    common = {
        "test_sample.py:1: imports _cells_600 from orienttrack.grids.construction",
        "test_sample.py:2: imports _memo from orienttrack",
        "test_sample.py:6: reads ._sphere_mesh of construction",
    }
    kernels = {
        "test_sample.py:3: imports the private module orienttrack._kernels.bingham",
        "test_sample.py:4: imports the private module orienttrack._kernels",
    }
    found = {folder: {u.split("/", 1)[1] for u in private_uses(tmp_path / folder / "test_sample.py")}
             for folder in ("distributions", "_kernels")}
    assert found == {"distributions": common | kernels, "_kernels": common}
