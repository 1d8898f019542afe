"""Data flows one way through the packages: a module imports only its own layer and the layers below, also in
imports made inside functions (which hide cycles rather than remove them)."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "python" / "macronav"

# Lowest first. Top-level modules are their own unit (macronav.core, macronav.seeds, ...); the package root
# ("__init__": the version and the Gymnasium registration by string) stays at the bottom, since every import of a
# submodule runs it first.
LAYERS = [
    {"__init__", "_core", "core", "seeds", "_atomic", "_runlock", "config_cli"},
    {"maps"},
    {"envs"},
    {"baselines"},
    {"models"},
    {"ssl"},
    {"rl"},
    {"deploy"},
    {"evaluation"},
    {"cli", "bench"},
]
RANK = {unit: i for i, layer in enumerate(LAYERS) for unit in layer}


def unit_of(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def imports(path: Path, module: str):
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names if a.name.startswith("macronav"))
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else []))
            if base == "macronav":  # from macronav import core, seeds (submodules) or ENV_ID (the root's names)
                for a in node.names:
                    sub = (PACKAGE / a.name).is_dir() or (PACKAGE / f"{a.name}.py").exists() or a.name == "_core"
                    yield f"macronav.{a.name}" if sub else "macronav"
            elif base.startswith("macronav."):
                yield base


def test_every_unit_has_a_layer():
    units = {p.stem if p.is_file() else p.name for p in PACKAGE.iterdir() if p.suffix == ".py" or (p / "__init__.py").exists()}
    units |= {"_core"}
    assert units - set(RANK) == set()


def test_no_module_imports_a_higher_layer():
    upward = set()
    for path in PACKAGE.rglob("*.py"):
        module = ".".join(("macronav",) + path.relative_to(PACKAGE).with_suffix("").parts)
        module = module.removesuffix(".__init__")
        for target in imports(path, module):
            if unit_of(target) in RANK and RANK[unit_of(target)] > RANK[unit_of(module)]:
                upward.add((module, target))
    assert upward == set()
