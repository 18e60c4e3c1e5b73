"""The shipped type stubs name every public symbol of the C++ module, and nothing that is not there."""
import ast
import pathlib

import quadpath
from quadpath import _core


def _stub_names():
    stub = pathlib.Path(quadpath.__file__).with_name("_core.pyi")
    tree = ast.parse(stub.read_text())
    names = set()
    for node in tree.body:
        if isinstance(node, (ast.ClassDef, ast.FunctionDef)):
            names.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
    return names


def test_stub_covers_the_module():
    public = {n for n in dir(_core) if not n.startswith("_")} | {"__version__"}
    stub = _stub_names() - {"ArrayLike", "NDArray"}
    assert public - stub == set(), "missing from _core.pyi"
    assert stub - public == set(), "in _core.pyi but not in _core"
