"""Library modules call no ``jax.jit`` at import: no ``jit`` call or decorator outside a function body in
``jaxclutter/`` (docs/STYLE.md), except in the one host-edge module that is named as such, the
trainer (``learn/trainer.py``). Elsewhere host edges that must compile are functions named for it
(``make_jitted_labeller``, ``jitted_run``, ``sample_regressor_jit``)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "jaxclutter"
HOST_EDGE_MODULES = {"learn/trainer.py"}  # the trainer: the issue names it as a host edge


def _is_jit(node: ast.AST) -> bool:
    """``jax.jit`` / ``nnx.jit`` / ``jit`` as a name or attribute (called or used as a decorator)."""
    target = node.func if isinstance(node, ast.Call) else node
    if isinstance(target, ast.Attribute):
        return target.attr == "jit"
    return isinstance(target, ast.Name) and target.id == "jit"


def module_level_jits(source: str) -> list[int]:
    """Line numbers of jit calls or decorators that run when the module is imported."""
    tree = ast.parse(source)
    lines: list[int] = []

    def visit(node: ast.AST, top: bool) -> None:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            if top and not isinstance(node, ast.Lambda):
                lines.extend(d.lineno for d in node.decorator_list
                             if _is_jit(d) or (isinstance(d, ast.Call) and any(_is_jit(a) for a in d.args)))
            return  # a function body runs later, not at import
        if top and isinstance(node, ast.Call) and _is_jit(node):
            lines.append(node.lineno)
        for child in ast.iter_child_nodes(node):
            visit(child, top)

    visit(tree, True)
    return lines


def test_scanner_finds_module_level_jit_and_ignores_function_bodies():
    src = ("import jax, functools\n"
           "f = jax.jit(lambda x: x)\n"
           "@jax.jit\ndef g(x):\n    return x\n"
           "@functools.partial(jax.jit, static_argnums=0)\ndef h(n, x):\n    return x\n"
           "def edge():\n    return jax.jit(g)\n"
           "class C:\n    k = jax.jit(g)\n")
    assert module_level_jits(src) == [2, 3, 6, 12]


@pytest.mark.parametrize("path", [p for p in sorted(PKG.rglob("*.py")) if str(p.relative_to(PKG)) not in HOST_EDGE_MODULES],
                         ids=lambda p: str(p.relative_to(PKG)))
def test_no_module_compiles_at_import(path):
    hits = module_level_jits(path.read_text())
    assert not hits, f"{path.relative_to(PKG.parent)} calls jit at import (lines {hits}); move it into a host-edge function"
