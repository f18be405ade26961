"""The package keeps its private names private: a static scan of every module under ``jaxclutter/``.

Rules (docs/STYLE.md, ``jaxclutter/core/__init__.py``):

* across packages, nothing with a leading underscore is imported: no ``_module`` in the dotted path and
  no ``_name`` (``from jaxclutter.urdf import _rot_x``), and no ``alias._name`` attribute access on an
  imported jaxclutter module;
* within one package a module may import its package's ``_module`` files (e.g. ``kinematics`` from
  its own private helpers), but not another module's ``_name``: those stay inside their module.

"Package" is the first component below ``jaxclutter`` (``jaxclutter.ik.clik`` -> ``ik``; a top-level
module such as ``jaxclutter.robots`` is its own package). Dunder names (``__version__``) are public.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "jaxclutter"


def _private(part: str) -> bool:
    return part.startswith("_") and not (part.startswith("__") and part.endswith("__"))


def _module_name(path: Path, root: Path) -> str:
    parts = path.relative_to(root.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _package(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _resolve(node: ast.ImportFrom, here: str, is_init: bool) -> str:
    """Absolute module of a (possibly relative) ``from ... import``."""
    if not node.level:
        return node.module or ""
    base = here.split(".")
    base = base if is_init else base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def violations(path: Path, root: Path = ROOT) -> list[str]:
    """Private imports of one module under package folder ``root``, as readable lines (empty when it follows the rules)."""
    here = _module_name(path, root)
    tree = ast.parse(path.read_text(), filename=str(path))
    out, aliases = [], {}
    where = lambda node: f"{path.relative_to(root.parent)}:{node.lineno}"  # noqa: E731
    is_module = lambda dotted: ((root.parent / Path(*dotted.split("."))).with_suffix(".py").exists()  # noqa: E731
                                or (root.parent / Path(*dotted.split(".")) / "__init__.py").exists())

    def check(target: str, name: str | None, node) -> None:
        if not target.startswith("jaxclutter"):
            return
        same = _package(target) == _package(here)
        if not same and any(_private(p) for p in target.split(".")):
            out.append(f"{where(node)} imports private module {target}")
        if name is not None and _private(name) and target != here:
            out.append(f"{where(node)} imports private name {name} from {target}")

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                check(a.name, None, node)
                if a.asname:
                    aliases[a.asname] = a.name
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(node, here, path.name == "__init__.py")
            for a in node.names:
                sub = f"{target}.{a.name}"
                if is_module(sub):
                    check(sub, None, node)  # ``from pkg import module``: a module, check its path
                    aliases[a.asname or a.name] = sub
                else:
                    check(target, a.name, node)
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases
                and _private(node.attr)):
            target = aliases[node.value.id]
            if target != here and target.startswith("jaxclutter"):
                out.append(f"{where(node)} uses private name {node.attr} of {target}")
    return out


def test_no_module_imports_another_modules_private_names():
    files = sorted(ROOT.rglob("*.py"))
    assert len(files) > 30  # the scan sees the package
    found = [v for f in files for v in violations(f)]
    assert found == [], "private names imported across modules:\n" + "\n".join(found)


@pytest.mark.parametrize("source, bad", [
    ("from jaxclutter.urdf import _rot_x\n", "private name _rot_x"),
    ("from jaxclutter.kinematics._chain import joint_axes\n", "private module jaxclutter.kinematics._chain"),
    ("from jaxclutter.dynamics.rnea import _V3\n", "private name _V3"),
    ("from jaxclutter.ik import clik\nclik._step\n", "private name _step of jaxclutter.ik.clik"),
    ("from jaxclutter.core.chain import joint_axes\n", None),
    ("from .rnea import rnea\n", None),
])
def test_the_scan_catches_private_imports(tmp_path, source, bad):
    """The scanner itself, on small files placed as a module of the dynamics package."""
    fake_root = tmp_path / "jaxclutter"
    (fake_root / "dynamics").mkdir(parents=True)
    (fake_root / "ik").mkdir()
    for mod in ("urdf.py", "dynamics/__init__.py", "dynamics/rnea.py", "ik/__init__.py", "ik/clik.py"):
        (fake_root / mod).write_text("")
    (fake_root / "dynamics" / "probe.py").write_text(source)
    found = violations(fake_root / "dynamics" / "probe.py", fake_root)
    if bad is None:
        assert found == []
    else:
        assert len(found) == 1 and bad in found[0]
