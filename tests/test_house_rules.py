"""The house rules of issue 18, checked on the source with :mod:`ast` (nothing is imported or run).

The product is every ``.py`` file under the folders ``pyproject.toml`` maps into ``yoyo``
(``[tool.setuptools.package-dir]``: ``yoyo/``, ``models/``, ``observer/``, ``twin/``,
``control/``, ``tools/``).

1. **Layering**: config (``yoyo/``, ``models/``) <- observer <- twin <- control <- tools. A module
   imports (at the top or inside a function, ``import x`` or ``from x import y``, absolute or
   relative) only ``yoyo`` modules of its own layer or of the layers to its left. A string that
   names a module (``importlib.import_module("yoyo.tools...")``, as ``yoyo/moved.py`` does) is not
   an import.
2. **One name per thing**: no two product modules share a file name (``__init__.py`` aside).
3. **Size**: no product function over :data:`MAX_FUNCTION` lines (from its ``def`` to its last
   line); a numba kernel (decorated with numba's ``njit``/``jit``, or with a name bound to one)
   may be longer if a comment in it or just above it says why it is "one piece". No product
   module over :data:`MAX_MODULE` lines, but :data:`LONG_MODULES`.
4. **No private names across modules**, in the product and in ``tests/``: no ``from yoyo... import
   _x`` (nor a private module in the path), and no ``m._x`` where ``m`` is an imported ``yoyo``
   module (also ``getattr(m, "_x")``, ``monkeypatch.setattr(m, "_x", ...)`` and patch targets
   spelled ``"yoyo.....x._y"``). Dunder names (``__init__``, ``__version__``) are not private.

Every failure lists each violation as ``file:line: rule: what``.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
import tomllib
from collections import defaultdict
from dataclasses import dataclass
from functools import cache
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: the layers, left to right: a layer may import itself and the layers to its left
LAYERS = ("config", "observer", "twin", "control", "tools")
#: the longest product function [lines, def to last line]
MAX_FUNCTION = 60
#: the longest product module [lines]
MAX_MODULE = 600
#: modules allowed over MAX_MODULE lines: the one registry of every config key, and the numba
#: kernels, one file on purpose (numba's cache is invalidated only by a change of the file a
#: kernel is defined in, and a kernel carries compiled copies of those it calls: split, an edit
#: could run stale code; its module doc)
LONG_MODULES = frozenset({"yoyo/config.py", "observer/analytic/compiled_kernels.py"})
#: the decorators that make a numba kernel
NUMBA_DECORATORS = frozenset({"njit", "jit"})
ONE_PIECE = re.compile(r"one piece", re.IGNORECASE)


# ----------------------------------------------------------------------------------------------
# The source


@dataclass(frozen=True)
class Module:
    """One source file: its path from the repository root, its dotted module name, its tree."""

    path: str
    name: str
    is_package: bool
    source: str
    tree: ast.Module


def parse(path: str, name: str, source: str) -> Module:
    return Module(path, name, path.endswith("__init__.py"), source, ast.parse(source, path))


def package_dirs() -> dict[str, Path]:
    """``[tool.setuptools.package-dir]`` of pyproject.toml: package -> its folder."""
    with open(REPO / "pyproject.toml", "rb") as fh:
        dirs = tomllib.load(fh)["tool"]["setuptools"]["package-dir"]
    return {pkg: REPO / folder for pkg, folder in dirs.items()}


def _module_name(pkg: str, rel: Path) -> str:
    parts = list(rel.with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join([pkg, *parts])


@cache
def product_modules() -> tuple[Module, ...]:
    out = []
    dirs = package_dirs()
    nested = {folder.resolve() for folder in dirs.values()}
    for pkg, folder in dirs.items():
        for f in sorted(folder.rglob("*.py")):
            rel = f.relative_to(folder)
            inner = [folder.joinpath(*rel.parts[:i]).resolve() for i in range(1, len(rel.parts))]
            if "__pycache__" in rel.parts or any(d in nested for d in inner):
                continue                   # another package's folder (an installed layout)
            out.append(parse(f.relative_to(REPO).as_posix(), _module_name(pkg, rel), f.read_text()))
    return tuple(out)


@cache
def suite_modules() -> tuple[Module, ...]:
    return tuple(parse(f.relative_to(REPO).as_posix(), _module_name("tests", f.relative_to(REPO / "tests")),
                       f.read_text()) for f in sorted((REPO / "tests").rglob("*.py")))


@cache
def product_names() -> frozenset[str]:
    """Every product module and package name (``yoyo.observer``, ``yoyo.observer.detector``...)."""
    return frozenset(m.name for m in product_modules())


def is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def layer(module: str) -> int | None:
    """The layer of a module name (index into :data:`LAYERS`), None outside ``yoyo``."""
    parts = module.split(".")
    if parts[0] != "yoyo":
        return None
    return LAYERS.index(parts[1]) if len(parts) > 1 and parts[1] in LAYERS[1:] else 0


def absolute(mod: Module, level: int, module: str | None) -> str:
    """The module ``from <level dots><module> import ...`` names, seen from ``mod``."""
    if not level:
        return module or ""
    base = mod.name if mod.is_package else mod.name.rpartition(".")[0]
    for _ in range(level - 1):
        base = base.rpartition(".")[0]
    return f"{base}.{module}" if module else base


def imports(mod: Module):
    """Every import of ``mod``: (line, the module imported, the names taken from it or [])."""
    for node in ast.walk(mod.tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield node.lineno, a.name, []
        elif isinstance(node, ast.ImportFrom):
            yield node.lineno, absolute(mod, node.level, node.module), [a.name for a in node.names]


# ----------------------------------------------------------------------------------------------
# The rules: each returns a list of "file:line: rule: what"


def layering(mod: Module, known: frozenset[str]) -> list[str]:
    own = layer(mod.name)
    out = []
    for line, target, names in imports(mod):
        targets = [target] + [f"{target}.{n}" for n in names if f"{target}.{n}" in known]
        for t in targets:
            lt = layer(t)
            if own is not None and lt is not None and lt > own:
                out.append(f"{mod.path}:{line}: layering: {mod.name} ({LAYERS[own]}) imports {t} "
                           f"({LAYERS[lt]}); a layer imports only itself and those to its left: "
                           f"{' <- '.join(LAYERS)}")
    return by_line(out)


def shared_file_names(mods) -> list[str]:
    by_name = defaultdict(list)
    for m in mods:
        if not m.is_package:
            by_name[Path(m.path).name].append(m.path)
    return [f"{p}:1: one name per thing: {name} is also {', '.join(q for q in paths if q != p)}"
            for name, paths in sorted(by_name.items()) if len(paths) > 1 for p in paths]


def _dotted(node: ast.AST) -> str | None:
    """``a.b.c`` for a chain of names and attributes, else None."""
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        base = _dotted(node.value)
        return f"{base}.{node.attr}" if base else None
    if isinstance(node, ast.Call):                  # @njit(cache=True): the callee
        return _dotted(node.func)
    return None


def numba_aliases(mod: Module) -> set[str]:
    """Names bound at module level to a numba decorator: ``_jit = njit(cache=True)``."""
    out = set()
    for node in mod.tree.body:
        if isinstance(node, ast.Assign):
            callee = _dotted(node.value)
            if callee and callee.rpartition(".")[2] in NUMBA_DECORATORS:
                out |= {t.id for t in node.targets if isinstance(t, ast.Name)}
    return out


def is_numba_kernel(fn: ast.FunctionDef, aliases: set[str]) -> bool:
    for d in fn.decorator_list:
        name = _dotted(d) or ""
        if name.rpartition(".")[2] in NUMBA_DECORATORS or name in aliases:
            return True
    return False


def _comment_lines(source: str) -> set[int]:
    lines = set()
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT and ONE_PIECE.search(tok.string):
            lines.add(tok.start[0])
    return lines


def says_one_piece(mod: Module, fn: ast.FunctionDef, comments: set[int]) -> bool:
    """A "one piece" comment in ``fn`` or in the comment block just above it (its decorators)."""
    top = min([fn.lineno] + [d.lineno for d in fn.decorator_list])
    lines = mod.source.splitlines()
    while top > 1 and lines[top - 2].lstrip().startswith("#"):
        top -= 1
    return any(top <= n <= fn.end_lineno for n in comments)


def sizes(mod: Module) -> list[str]:
    out = []
    n_lines = len(mod.source.splitlines())
    if n_lines > MAX_MODULE and mod.path not in LONG_MODULES:
        out.append(f"{mod.path}:1: size: the module has {n_lines} lines, at most {MAX_MODULE}")
    aliases = numba_aliases(mod)
    comments = None
    for fn in ast.walk(mod.tree):
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        n = fn.end_lineno - fn.lineno + 1
        if n <= MAX_FUNCTION:
            continue
        if is_numba_kernel(fn, aliases):
            comments = _comment_lines(mod.source) if comments is None else comments
            if not says_one_piece(mod, fn, comments):
                out.append(f"{mod.path}:{fn.lineno}: size: numba kernel {fn.name} has {n} lines, over "
                           f"{MAX_FUNCTION} without a comment saying why it is one piece")
        else:
            out.append(f"{mod.path}:{fn.lineno}: size: {fn.name} has {n} lines, at most {MAX_FUNCTION}")
    return out


def private_imports(mod: Module) -> list[str]:
    out = []
    for line, target, names in imports(mod):
        if layer(target) is None:
            continue
        bad = [p for p in target.split(".") if is_private(p)] + [n for n in names if is_private(n)]
        out += [f"{mod.path}:{line}: private name: imports {n} from {target}" for n in bad]
    return by_line(out)


def module_aliases(mod: Module, known: frozenset[str]) -> dict[str, str]:
    """Local name -> the product module it is bound to by an import in ``mod``."""
    out = {}
    for node in ast.walk(mod.tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if layer(a.name) is None:
                    continue
                if a.asname:                           # import yoyo.twin.mjcf as mjcf
                    out[a.asname] = a.name
                else:                                  # import yoyo.twin.mjcf binds yoyo
                    top = a.name.partition(".")[0]
                    out[top] = top
        elif isinstance(node, ast.ImportFrom):
            base = absolute(mod, node.level, node.module)
            for a in node.names:
                if f"{base}.{a.name}" in known:
                    out[a.asname or a.name] = f"{base}.{a.name}"
    return out


def _resolve(node: ast.AST, aliases: dict[str, str], known: frozenset[str]) -> str | None:
    """The product module ``node`` (a name or attribute chain) stands for, if any."""
    dotted = _dotted(node) if isinstance(node, (ast.Name, ast.Attribute)) else None
    if not dotted:
        return None
    first, _, rest = dotted.partition(".")
    if first not in aliases:
        return None
    full = f"{aliases[first]}.{rest}" if rest else aliases[first]
    return full if full in known or full == "yoyo" else None


def private_attributes(mod: Module, known: frozenset[str]) -> list[str]:
    aliases = module_aliases(mod, known)
    out = []
    for node in ast.walk(mod.tree):
        if isinstance(node, ast.Attribute) and is_private(node.attr):
            target = _resolve(node.value, aliases, known)
            if target:
                out.append(f"{mod.path}:{node.lineno}: private name: uses {target}.{node.attr}")
        elif isinstance(node, ast.Call) and node.args:
            callee = (_dotted(node.func) or "").rpartition(".")[2]
            first = node.args[0]
            if (callee in ("getattr", "setattr", "hasattr", "delattr") and len(node.args) >= 2
                    and isinstance(node.args[1], ast.Constant) and isinstance(node.args[1].value, str)
                    and is_private(node.args[1].value)):
                target = _resolve(first, aliases, known)
                if target:
                    out.append(f"{mod.path}:{node.lineno}: private name: {callee}({target}, "
                               f"{node.args[1].value!r})")
            elif (callee in ("setattr", "delattr", "patch") and isinstance(first, ast.Constant)
                  and isinstance(first.value, str) and first.value.startswith("yoyo.")
                  and any(is_private(p) for p in first.value.split("."))):
                out.append(f"{mod.path}:{node.lineno}: private name: {callee}({first.value!r})")
    return by_line(out)


def by_line(violations: list[str]) -> list[str]:
    """``violations`` in file and line order."""
    def key(v: str):
        path, line, _ = v.split(":", 2)
        return path, int(line)
    return sorted(violations, key=key)


def _fail(violations: list[str], rule: str) -> None:
    assert not violations, f"{len(violations)} violation(s) of the {rule} rule:\n" + "\n".join(violations)


# ----------------------------------------------------------------------------------------------
# The rules on the tree


def test_the_product_is_found():
    names = product_names()
    assert {"yoyo.config", "yoyo.observer", "yoyo.twin.mjcf", "yoyo.control.energy",
            "yoyo.tools.campaign.spec", "yoyo.models"} <= names
    assert {layer(n) for n in names} == set(range(len(LAYERS)))


def test_layering():
    known = product_names()
    _fail([v for m in product_modules() for v in layering(m, known)], "layering")


def test_no_two_modules_share_a_file_name():
    _fail(shared_file_names(product_modules()), "one name per thing")


def test_sizes():
    _fail([v for m in product_modules() for v in sizes(m)], "size")


def test_no_private_name_is_imported():
    _fail([v for m in product_modules() + suite_modules() for v in private_imports(m)], "private name")


def test_no_private_module_attribute_is_used():
    known = product_names()
    _fail([v for m in product_modules() + suite_modules() for v in private_attributes(m, known)],
          "private name")


# ----------------------------------------------------------------------------------------------
# The checkers catch what they are for (made-up modules)

KNOWN = frozenset({"yoyo", "yoyo.config", "yoyo.observer", "yoyo.observer.ilo",
                   "yoyo.observer.ilo.luenberger", "yoyo.twin", "yoyo.twin.mjcf", "yoyo.tools",
                   "yoyo.tools.cli"})


def test_layering_sees_every_kind_of_import():
    src = ("import yoyo.tools.cli\n"
           "from yoyo.twin import mjcf\n"
           "from yoyo import twin\n"
           "from ... import tools\n"
           "def f():\n    from yoyo.twin.mjcf import build_spec\n"
           "from . import luenberger\n"
           "from yoyo.config import load_config\n"
           "import numpy\n"
           "s = 'yoyo.tools.cli'\n")
    out = layering(parse("observer/ilo/x.py", "yoyo.observer.ilo.x", src), KNOWN)
    assert [v.split(":")[1] for v in out] == ["1", "2", "2", "3", "4", "6"], out
    assert all("layering" in v and "observer/ilo/x.py" in v for v in out)


def test_relative_imports_resolve_from_the_package():
    pkg = parse("observer/ilo/__init__.py", "yoyo.observer.ilo", "")
    mod = parse("observer/ilo/luenberger.py", "yoyo.observer.ilo.luenberger", "")
    assert absolute(pkg, 1, "luenberger") == "yoyo.observer.ilo.luenberger"
    assert absolute(mod, 1, None) == "yoyo.observer.ilo"
    assert absolute(mod, 2, "analytic") == "yoyo.observer.analytic"
    assert layer("yoyo.moved") == 0 and layer("yoyo.tools.cli.main") == 4 and layer("numpy") is None


def test_size_rules():
    body = "".join(f"    x = {i}\n" for i in range(60))
    long_fn = f"def f():\n{body}"
    assert sizes(parse("a/m.py", "yoyo.m", long_fn))[0].startswith("a/m.py:1: size: f has 61 lines")
    assert sizes(parse("a/m.py", "yoyo.m", "def f():\n" + body[: -len("    x = 59\n")])) == []
    kernel = f"_jit = njit(cache=True)\n\n\n@_jit\n{long_fn}"
    assert "numba kernel f" in sizes(parse("a/k.py", "yoyo.k", kernel))[0]
    for ok in (f"# the loop is one piece: numba inlines nothing across it\n@_jit\n{long_fn}",
               f"@numba.njit(cache=True)\ndef f():\n    # One piece: ...\n{body}"):
        assert sizes(parse("a/k.py", "yoyo.k", f"_jit = njit(cache=True)\n{ok}")) == [], ok
    doc_only = f'@_jit\ndef f():\n    """one piece"""\n{body}'
    assert sizes(parse("a/k.py", "yoyo.k", f"_jit = njit()\n{doc_only}")) != []      # not a comment
    big = "x = 1\n" * 601
    assert sizes(parse("a/m.py", "yoyo.m", big)) and not sizes(parse("yoyo/config.py", "yoyo.config", big))


def test_shared_file_names():
    mods = [parse(p, "yoyo.x", "") for p in ("twin/model.py", "observer/model.py", "twin/__init__.py",
                                              "observer/__init__.py", "tools/cli/main.py")]
    out = shared_file_names(mods)
    assert len(out) == 2 and all("model.py" in v for v in out)


def test_private_name_rules():
    src = ("from yoyo.config import _check, __version__, load_config\n"
           "from .luenberger import _gain\n"
           "import yoyo.twin.mjcf as mjcf\n"
           "import yoyo.observer.ilo\n"
           "from yoyo.observer.ilo import luenberger as L\n"
           "from yoyo.twin.mjcf import build_spec\n"
           "mjcf._set_spool(1)\n"
           "yoyo.observer.ilo._state\n"
           "L._private\n"
           "build_spec._cache\n"
           "mjcf.__doc__\n"
           "getattr(mjcf, '_set_spool')\n"
           "monkeypatch.setattr(L, '_x', 1)\n"
           "monkeypatch.setattr('yoyo.twin.mjcf._x', 1)\n"
           "self._x\n")
    mod = parse("observer/ilo/x.py", "yoyo.observer.ilo.x", src)
    imp = private_imports(mod)
    assert [v.split(":")[1] for v in imp] == ["1", "2"] and "_check" in imp[0] and "_gain" in imp[1]
    att = private_attributes(mod, KNOWN)
    assert [v.split(":")[1] for v in att] == ["7", "8", "9", "12", "13", "14"], att
