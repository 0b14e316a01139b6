"""The import rules of fallctl's layers, read from the source (no module is imported).

model -> maths -> config -> plant -> systems -> diagrams -> app: a module imports fallctl
only from its own layer or a lower one; nothing imports the app; the maths never imports
the plant, systems or geometry parts of pydrake; the model imports nothing of fallctl but
``fallctl.errors``.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
LAYERS = ("errors", "model", "maths", "config", "plant", "systems", "diagrams", "app")
MATHS_BANNED = ("pydrake.systems", "pydrake.multibody", "pydrake.geometry")


def module_files():
    """(dotted module name, path) of every fallctl module, diagrams/ as fallctl.diagrams."""
    for path in sorted((ROOT / "fallctl").rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        yield ".".join(p for p in parts if p != "__init__"), path
    for path in sorted((ROOT / "diagrams").rglob("*.py")):
        parts = ("fallctl",) + path.relative_to(ROOT).with_suffix("").parts
        yield ".".join(p for p in parts if p != "__init__"), path


def layer_of(module: str) -> int | None:
    """Index of the layer holding ``module`` (None for the package root)."""
    parts = module.split(".")
    if len(parts) < 2:
        return None
    return LAYERS.index(parts[1])


def imports_of(path: Path) -> list[tuple[int, str]]:
    """(line, module) of every import statement in the file, at any depth."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.lineno, node.module))
    return found


def violations() -> list[str]:
    """Every import that breaks a layer rule, as 'file:line: reason'."""
    bad = []
    for module, path in module_files():
        own = layer_of(module)
        if own is None:
            continue
        where = path.relative_to(ROOT)
        for line, target in imports_of(path):
            if target == "diagrams" or target.startswith("diagrams."):
                bad.append(f"{where}:{line}: imports top-level '{target}' (use fallctl.diagrams)")
            if LAYERS[own] == "maths" and target.startswith(MATHS_BANNED):
                bad.append(f"{where}:{line}: maths imports '{target}'")
            if not target.startswith("fallctl."):
                continue
            other = layer_of(target)
            if other is None:
                continue
            if other > own:
                bad.append(
                    f"{where}:{line}: {LAYERS[own]} imports {target} from the higher layer "
                    f"{LAYERS[other]}"
                )
            if LAYERS[own] == "model" and LAYERS[other] not in ("errors", "model"):
                bad.append(f"{where}:{line}: model imports '{target}'")
    return bad


def test_every_module_is_in_a_layer():
    for module, _ in module_files():
        if module != "fallctl":
            assert module.split(".")[1] in LAYERS, module


def test_imports_only_go_down_the_layers():
    assert violations() == []


def test_the_check_catches_an_upward_import(tmp_path, monkeypatch):
    # A maths module importing the plant and the app is reported, twice.
    fake = tmp_path / "fallctl" / "maths" / "bad.py"
    fake.parent.mkdir(parents=True)
    fake.write_text("from fallctl.plant.scene import add_scene\nimport pydrake.systems.framework\n")
    (tmp_path / "diagrams").mkdir()
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    found = violations()
    assert len(found) == 2
    assert "maths imports fallctl.plant.scene from the higher layer plant" in found[0]
    assert "maths imports 'pydrake.systems.framework'" in found[1]


def test_diagrams_is_not_a_top_level_package(tmp_path):
    # Run outside the repository so that the working directory is not on sys.path.
    code = (
        "import importlib.util, fallctl.diagrams.wall_fall\n"
        "assert importlib.util.find_spec('diagrams') is None\n"
    )
    subprocess.run([sys.executable, "-c", code], cwd=tmp_path, check=True)


if __name__ == "__main__":
    pytest.main([__file__])
