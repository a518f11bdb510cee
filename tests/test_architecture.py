"""The package's shape (issue 10, STYLE.md's direction of dependence), checked on the source.

- The core works without Pinocchio, meshcat, matplotlib, tqdm and numba (run with them
  blocked), and no core module imports them, at module or at function level (AST scan).
  The core: rotation, kinematics, jacobians, planar, errors, _validate, constraints/*,
  mechanism, analysis, models and the kernel loader ``_kernels/__init__``. The loader
  reaches the compiled twins (``_kernels/tree.py``, ``_kernels/constraints.py``, which
  import numba and are not core) only through ``importlib.import_module`` with their
  ``mbkin._kernels.*`` names; an import statement of a twin, or an ``import_module`` of
  a blocked package, fails the scan. A core module imports no mbkin module outside the
  core (robot, viz, bench, cli, commands, the twins).
- ``import mbkin`` loads none of the optional packages (nor scipy: the import stays
  fast), and the lazily loaded names are the ones type checkers see.
- At most 3 imports of another module's ``_private`` names across mbkin/ (an import
  of a private *module*, such as ``_validate``, is a module of its package and is not
  counted; attribute access such as ``mo._slot_motion`` is not an import).
- No test module (``tests/test_*.py``) imports another test module or conftest; the
  shared helpers are ``tests/_*.py``.
- No module of mbkin/ has more than 450 lines of code (docstrings, comments and blank
  lines not counted).
"""

import ast
import io
import json
import subprocess
import sys
import tokenize
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "mbkin"
BLOCKED = ("pinocchio", "meshcat", "matplotlib", "tqdm", "numba")
CORE = ("rotation", "kinematics", "jacobians", "planar", "errors", "_validate", "mechanism",
        "analysis", "_solver", "models", "_kernels/__init__", "_rank", "_mobility",
        "_motion_text")
MAX_PRIVATE_IMPORTS = 3
MAX_CODE_LINES = 450


def _core_files():
    files = [PKG / f"{name}.py" for name in CORE]
    files += sorted((PKG / "constraints").glob("*.py"))
    return files


def _module_name(path):
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_package(path):
    return path.name == "__init__.py"


def _resolve(path, node):
    """Absolute module name of an ImportFrom in the file `path`."""
    if node.level == 0:
        return node.module or ""
    base = _module_name(path).split(".")
    if not _is_package(path):
        base = base[:-1]
    base = base[:len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(path):
    """(absolute module name, line) of every import in `path`, at any depth of the AST.

    ``from X import name`` gives ``X.name`` as well as ``X`` (name may be a submodule);
    ``importlib.import_module("literal")`` and ``__import__("literal")`` count too.
    """
    tree = ast.parse(path.read_text(), filename=str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(alias.name, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            mod = _resolve(path, node)
            out.append((mod, node.lineno))
            out += [(f"{mod}.{alias.name}", node.lineno) for alias in node.names]
        elif isinstance(node, ast.Call):
            fn = node.func
            name = fn.attr if isinstance(fn, ast.Attribute) else getattr(fn, "id", None)
            if name in ("import_module", "__import__") and node.args \
                    and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str):
                out.append((node.args[0].value, node.lineno))
    return out


def _mbkin_module_exists(name):
    rel = Path(*name.split("."))
    return (ROOT / rel.with_suffix(".py")).is_file() or (ROOT / rel / "__init__.py").is_file()


def _is_core(name):
    """Whether the mbkin module or name `name` (``mbkin.x.y``) lies in the core."""
    parts = name.split(".")[1:]
    if not parts:
        return True   # the package itself
    if parts[0] == "constraints":
        return True
    if parts[0] == "_kernels":
        # the loader package (and names in it); not the compiled twins
        return len(parts) == 1 or not _mbkin_module_exists(".".join(name.split(".")[:3]))
    return parts[0] in CORE


# --- the core -------------------------------------------------------------------------------

CODE = r"""
import sys
for name in ("pinocchio", "meshcat", "matplotlib", "tqdm", "numba"):
    sys.modules[name] = None          # importing any of them now raises ImportError
import warnings
import numpy as np
import mbkin
warnings.simplefilter("ignore")       # the four-bar's redundancy note
sol = mbkin.analyze(mbkin.load_mechanism("fourbar"), np.linspace(0.0, 0.5, 6))
body = mbkin.BodyMotion(np.zeros(3), np.eye(3), np.zeros((4, 3)), [[0, 0, 2.0]] + [[0, 0, 0]] * 3)
pm = mbkin.point_motion(body, [1.0, 0.0, 0.0])
import json
print(json.dumps([list(sol.x.shape), float(sol.residual.max()), pm.acceleration.tolist()]))
"""


def test_core_without_edge_packages():
    r = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    shape, residual, acc = json.loads(r.stdout)
    assert shape == [6, 3, 4, 6]
    assert residual <= 1e-11
    # a point 1 m from the axis of a body spinning at 2 rad/s: centripetal acceleration 4 m/s^2
    assert np.abs(np.array(acc) - [-4.0, 0.0, 0.0]).max() < 1e-15


def test_core_modules_import_no_edge_package():
    files = _core_files()
    assert len(files) >= len(CORE) + 2 and all(f.is_file() for f in files)
    bad = []
    for path in files:
        for name, line in _imports(path):
            top = name.split(".")[0]
            where = f"{path.relative_to(ROOT)}:{line}"
            if top in BLOCKED:
                bad.append(f"{where} imports {name}")
            elif top == "mbkin" and _mbkin_module_exists(name) and not _is_core(name):
                bad.append(f"{where} imports {name} (outside the core)")
    assert bad == []


def test_the_scan_sees_function_level_and_importlib_imports(tmp_path):
    # the scanner itself: a nested import and an import_module call of a blocked package
    src = tmp_path / "probe.py"
    src.write_text("import importlib\n\ndef f():\n    import tqdm\n    from numba import njit\n"
                   "    return importlib.import_module('pinocchio')\n")
    names = {n for n, _ in _imports(src)}
    assert {"tqdm", "numba", "pinocchio"} <= names


IMPORT_CODE = r"""
import json, sys
import mbkin
print(json.dumps(sorted(sys.modules)))
"""


def test_import_mbkin_loads_no_optional_package():
    r = subprocess.run([sys.executable, "-c", IMPORT_CODE], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    loaded = set(json.loads(r.stdout))
    heavy = [m for m in loaded if m.split(".")[0] in BLOCKED + ("scipy", "example_robot_data")]
    assert heavy == []
    edges = [m for m in loaded if m.split(".")[:2] in (["mbkin", "robot"], ["mbkin", "viz"],
                                                       ["mbkin", "bench"], ["mbkin", "commands"])]
    assert edges == []


def _init_tables():
    """mbkin/__init__.py's _LAZY, its TYPE_CHECKING imports, __all__ and its eager imports."""
    tree = ast.parse((PKG / "__init__.py").read_text())
    lazy, checked, all_, eager = None, {}, None, set()
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            eager.update(alias.asname or alias.name for alias in node.names)
        elif isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name):
            if node.targets[0].id == "_LAZY":
                lazy = ast.literal_eval(node.value)
            elif node.targets[0].id == "__all__":
                all_ = ast.literal_eval(node.value)
        elif isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            for imp in node.body:
                assert isinstance(imp, ast.ImportFrom) and imp.level == 1
                for alias in imp.names:
                    checked[alias.asname or alias.name] = imp.module.split(".")[0]
    return lazy, checked, all_, eager


def test_lazy_names_are_visible_to_type_checkers():
    lazy, checked, all_, eager = _init_tables()
    required = {"Robot", "Mechanism", "Joint", "RedundantConstraintWarning", "RobotMotion",
                "Solution", "load_robot", "assemble", "analyze", "load_mechanism"}
    assert required <= set(lazy) | eager          # each one lazy or imported for real
    assert checked == lazy            # each lazy name is imported under TYPE_CHECKING from its module
    assert not set(lazy) & eager
    assert (set(lazy) | (required & eager)) <= set(all_) and len(all_) == len(set(all_))


def test_lazy_names_resolve_to_their_classes():
    import mbkin

    for name, module in _init_tables()[0].items():
        mod = __import__(f"mbkin.{module}", fromlist=[name])
        assert getattr(mbkin, name) is getattr(mod, name), name
    assert issubclass(mbkin.RedundantConstraintWarning, Warning)
    assert all(hasattr(mbkin, name) for name in mbkin.__all__)


# --- private names --------------------------------------------------------------------------

def _private_imports():
    out = []
    for path in sorted(PKG.rglob("*.py")):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if not isinstance(node, ast.ImportFrom):
                continue
            mod = _resolve(path, node)
            if mod.split(".")[0] != "mbkin":
                continue
            for alias in node.names:
                name = alias.name
                if not name.startswith("_") or name.startswith("__"):
                    continue
                if _mbkin_module_exists(f"{mod}.{name}"):
                    continue   # a private module of the package, not a private name
                out.append(f"{path.relative_to(ROOT)}:{node.lineno} {mod}.{name}")
    return out


def test_the_private_import_count_sees_relative_imports():
    probe = PKG / "kinematics.py"
    node = ast.parse("from .rotation import _skew, skew\nfrom . import _validate\n").body
    assert _resolve(probe, node[0]) == "mbkin.rotation"
    assert _resolve(PKG / "robot" / "model.py", ast.parse("from ..kinematics import x").body[0]) \
        == "mbkin.kinematics"
    assert _mbkin_module_exists("mbkin._validate") and not _mbkin_module_exists("mbkin.rotation._skew")


def test_few_imports_of_private_names():
    found = _private_imports()
    assert len(found) <= MAX_PRIVATE_IMPORTS, "\n".join(found)


# --- tests ----------------------------------------------------------------------------------

def test_no_test_module_imports_another():
    tests = ROOT / "tests"
    names = {p.stem for p in tests.glob("test_*.py")} | {"conftest"}
    bad = []
    for path in sorted(tests.glob("test_*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            mods = []
            if isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                mods = [node.module or ""] + ([a.name for a in node.names] if node.level else [])
            for m in mods:
                last = m.split(".")
                if last[-1] in names or (len(last) > 1 and last[0] == "tests" and last[1] in names):
                    bad.append(f"{path.name}:{node.lineno} imports {m}")
    assert bad == []


# --- size -----------------------------------------------------------------------------------

def code_lines(source):
    """Lines of code of a Python source: not blank, not only a comment, not in a docstring."""
    tree = ast.parse(source)
    doc = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                doc.update(range(body[0].lineno, body[0].end_lineno + 1))
    lines = set()
    skip = (tokenize.COMMENT, tokenize.NL, tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT,
            tokenize.ENDMARKER, tokenize.ENCODING)
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type not in skip:
            lines.update(range(tok.start[0], tok.end[0] + 1))
    return len(lines - doc)


def test_code_lines_counts_code_only():
    src = ('"""Module\n\ndocstring."""\n\n# a comment\nimport os  # trailing\n\n\n'
           'def f(x):\n    """Doc."""\n    s = """not a\n    docstring"""\n    return (x,\n            s)\n')
    # import os; def f; s = (2 lines); return (2 lines)
    assert code_lines(src) == 6


def test_no_module_over_450_lines_of_code():
    big = {str(p.relative_to(ROOT)): n for p in sorted(PKG.rglob("*.py"))
           if (n := code_lines(p.read_text())) > MAX_CODE_LINES}
    assert big == {}
