"""The shipped type stub ``macronav/_core.pyi`` describes the compiled module: the same public names, the same
parameter names and order, and it is installed with the package."""

import ast
import re
from pathlib import Path

import macronav
from macronav import _core

STUB = Path(macronav.__file__).with_name("_core.pyi")


def stub_tree():
    return ast.parse(STUB.read_text())


def public(names):
    return {n for n in names if not n.startswith("_")} | ({"__version__"} & set(names))


def binding_params(func):
    """Parameter names from pybind11's signature line, e.g. ``f(a: object, b: int = 1) -> int``."""
    line = func.__doc__.splitlines()[0]
    inner = line[line.index("(") + 1 : line.rindex(")")]
    names = []
    depth = 0
    token = ""
    for ch in inner + ",":  # split at top-level commas (defaults may hold lists)
        if ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
        if ch == "," and depth == 0:
            if token.strip():
                names.append(re.match(r"\s*(\*{0,2}\w+)", token).group(1))
            token = ""
        else:
            token += ch
    return [n for n in names if n not in ("self", "**kwargs")]


def stub_params(node):
    return [a.arg for a in node.args.args if a.arg != "self"]


def test_stub_is_installed_with_the_package():
    assert STUB.is_file()
    assert STUB.with_name("py.typed").is_file()


def test_stub_names_match_the_module():
    tree = stub_tree()
    names = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.AnnAssign):
            names.add(node.target.id)
    assert public(names) == public(dir(_core))


def test_stub_signatures_match_the_bindings():
    tree = stub_tree()
    funcs = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}
    for name, node in funcs.items():
        assert stub_params(node) == binding_params(getattr(_core, name)), name
    classes = {n.name: n for n in tree.body if isinstance(n, ast.ClassDef) and not n.name.startswith("_")}
    for cname, cnode in classes.items():
        cls = getattr(_core, cname)
        members = {n.name: n for n in cnode.body if isinstance(n, ast.FunctionDef)}
        assert public(members) == public(dir(cls)) - {"__version__"}, cname
        for mname, mnode in members.items():
            if any(isinstance(d, ast.Name) and d.id == "property" for d in mnode.decorator_list):
                assert isinstance(getattr(cls, mname), property), (cname, mname)
            elif mname != "__init__" or cname == "OccupancyMap3D":
                assert stub_params(mnode) == binding_params(getattr(cls, mname)), (cname, mname)


def test_stub_types_are_never_bare_object():
    for node in ast.walk(stub_tree()):
        if isinstance(node, ast.arg) and node.annotation is not None:
            assert "object" not in ast.unparse(node.annotation), node.arg
