"""Source audits of the house rules over ``meshlevel/`` and ``meshlevel_cli/``.

The tests in test_api.py and test_imports.py assert on these counts; run as a script to print them
for any checkout (``python tests/audit.py [ROOT]``, ROOT the repository folder, default this one):

* functions with more than ten parameters (``self``/``cls`` not counted; the click command
  functions of ``meshlevel_cli/`` excepted: click passes one parameter per option);
* private names used across modules (the rule is in :func:`private_name_uses`);
* import cycles between the packages' modules (imports deferred into functions included);
* imports of the packages' own modules made inside a function (every project import stands at the top
  of its module, where a reader sees which way the module depends);
* timing figures in code (comments, docstrings and strings of ``.py``, ``.c`` and ``.h`` files).

Everything is read from the source with ``ast`` and regular expressions, nothing is imported, so
an old commit (``git archive COMMIT | tar -x -C DIR``) is audited by the same rules as HEAD.
"""

from __future__ import annotations

import ast
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]

#: The packages audited: folder in the repository -> package name.
PACKAGES = {"meshlevel": "meshlevel", "meshlevel_cli": "meshlevel_cli"}

#: A number followed by ``s`` or ``ms`` as a word: a duration. Sizes ("#V by 3"), units of an API
#: (a report key named seconds, world units²) and identifiers whose digit follows a letter (``c1s``)
#: are not durations and do not match.
TIMING = re.compile(r"(?<![A-Za-z_])[0-9](\.[0-9]+)? ?(ms|s)\b")

#: Attributes with a leading underscore that are public API of the standard library (namedtuple).
PUBLIC_UNDERSCORE = {"_replace", "_asdict", "_fields", "_make", "_field_defaults"}


def is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def modules(root: pathlib.Path = ROOT) -> dict[str, pathlib.Path]:
    """Dotted module name -> source file, for every ``.py`` file of the audited packages."""
    out = {}
    for folder, package in PACKAGES.items():
        for path in sorted((root / folder).rglob("*.py")):
            parts = [package, *path.relative_to(root / folder).with_suffix("").parts]
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


def extensions(root: pathlib.Path = ROOT) -> set[str]:
    """Dotted names of the compiled kernel modules (one ``.c`` source each, e.g. meshlevel.convert._pointtri)."""
    out = set()
    for folder, package in PACKAGES.items():
        for path in (root / folder).rglob("*.c"):
            out.add(".".join([package, *path.relative_to(root / folder).with_suffix("").parts]))
    return out


def _parse(path: pathlib.Path) -> ast.Module:
    return ast.parse(path.read_text(encoding="utf-8"), str(path))


def _resolve(name: str, path: pathlib.Path, node: ast.ImportFrom) -> str:
    """The absolute module of ``from ... import`` in module ``name``."""
    if not node.level:
        return node.module or ""
    base = name if path.name == "__init__.py" else name.rpartition(".")[0]
    parts = base.split(".")
    root = ".".join(parts[: len(parts) - node.level + 1])
    return f"{root}.{node.module}" if node.module else root


# ---------------------------------------------------------------------------------- parameters
def _is_click_command(node: ast.FunctionDef) -> bool:
    """Decorated with ``@click.command``/``@<group>.command``/``@click.option``/... (click fills the parameters)."""
    for dec in node.decorator_list:
        target = dec.func if isinstance(dec, ast.Call) else dec
        if isinstance(target, ast.Attribute) and target.attr in ("command", "group", "option", "argument"):
            return True
    return False


def parameter_count(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    a = node.args
    n = len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs) + (a.vararg is not None) + (a.kwarg is not None)
    first = (a.posonlyargs + a.args)[:1]
    if first and first[0].arg in ("self", "cls"):
        n -= 1
    return n


def over_ten_parameters(root: pathlib.Path = ROOT) -> dict[tuple[str, str], int]:
    """(file, function) -> parameter count, for the functions over ten parameters."""
    over = {}
    for name, path in modules(root).items():
        for node in ast.walk(_parse(path)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and parameter_count(node) > 10:
                if name.startswith("meshlevel_cli") and _is_click_command(node):
                    continue
                over[(str(path.relative_to(root)), node.name)] = parameter_count(node)
    return over


# ---------------------------------------------------------------------------------- private names
def _class_privates(cls: ast.ClassDef) -> set[str]:
    """Private attributes a class defines: methods, class-level names, ``self._a = ...`` in its methods."""
    out = set()
    for node in cls.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            out.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            for t in node.targets if isinstance(node, ast.Assign) else [node.target]:
                if isinstance(t, ast.Name):
                    out.add(t.id)
    for node in ast.walk(cls):
        if isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store) \
                and isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"):
            out.add(node.attr)
    return {n for n in out if is_private(n)}


def _module_allowed(importer: str, module: str) -> bool:
    """A private module (a dotted component with a leading underscore) is private to its package:
    the package's own modules, sub-packages included, may import it."""
    parts = module.split(".")
    for i, part in enumerate(parts):
        if is_private(part):
            package = ".".join(parts[:i])
            if not (importer == package or importer.startswith(package + ".")):
                return False
    return True


def _imported_names(name: str, path: pathlib.Path, tree: ast.Module) -> dict[str, str]:
    """Local name -> dotted name it is bound to by an import (``from .x import Y`` binds Y to ``pkg.x.Y``)."""
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                out[a.asname or a.name.split(".")[0]] = a.name if a.asname else a.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom):
            mod = _resolve(name, path, node)
            for a in node.names:
                out[a.asname or a.name] = f"{mod}.{a.name}"
    return out


def private_name_uses(root: pathlib.Path = ROOT) -> list[str]:
    """Every use of another module's private name in the audited packages, as ``"file:line: what"``.

    The rule: a name with a leading underscore (dunders aside) is private to the module that defines it.

    * A function, class, constant or attribute ``_x`` defined in module ``m`` is private to ``m``: no
      other module imports it (``from m import _x``), reads it as ``m._x``, or reads or writes it as an
      attribute of an object of another module's class, a subclass's ``self._x`` of a base class
      defined elsewhere included.
    * A module whose name starts with an underscore (``meshlevel/_kernels.py``, ``meshlevel/io/_common.py``,
      the compiled kernels such as ``meshlevel.convert._pointtri``) is private to its package: the modules
      of that package (its sub-packages included) may import it, nothing outside. The compiled kernels are
      loaded through ``meshlevel._kernels.load("meshlevel.convert._pointtri")``: a name in a string, no
      import; the module object it returns is bound to a private name of the module that loads it.
    * ``_replace``, ``_asdict``, ... are the public API of ``collections.namedtuple``.

    ``ast`` does not know the type of ``obj`` in ``obj._x``: such a use counts as one across modules
    unless a class of the same module defines ``_x``. ``self._x``/``cls._x`` inside a class is judged by
    that class: its own ``_x`` unless a base class of another module (or of another package) defines or
    needs it.
    """
    mods = modules(root)
    ours = set(mods) | extensions(root)
    trees = {name: _parse(path) for name, path in mods.items()}
    classes = {}  # "module.Class" -> (ClassDef, module)
    for name, tree in trees.items():
        for node in tree.body:
            if isinstance(node, ast.ClassDef):
                classes[f"{name}.{node.name}"] = (node, name)

    def base_privates(cls: ast.ClassDef, module: str, bound: dict[str, str], seen: set[str]) -> set[str] | None:
        """Private attributes the base classes of ``cls`` define in other modules; None: a base outside ours."""
        out: set[str] = set()
        outside = False
        for b in cls.bases:
            dotted = ast.unparse(b)
            if dotted == "object":
                continue
            head, _, rest = dotted.partition(".")
            full = f"{bound[head]}.{rest}".rstrip(".") if head in bound else f"{module}.{dotted}"
            if full not in classes:
                outside = True  # a base of another package (Exception, a NamedTuple, click's classes)
                continue
            if full in seen:
                continue
            seen.add(full)
            bcls, bmod = classes[full]
            if bmod != module:
                out |= _class_privates(bcls)
            deeper = base_privates(bcls, bmod, _imported_names(bmod, mods[bmod], trees[bmod]), seen)
            if deeper is None:
                outside = True
            else:
                out |= deeper
        return None if outside and not out else out

    out = []
    for name, path in mods.items():
        tree = trees[name]
        rel = path.relative_to(root)
        bound = _imported_names(name, path, tree)
        module_aliases: dict[str, str] = {}  # local name -> our module it is bound to
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.split(".")[0] in PACKAGES.values():
                        if not _module_allowed(name, a.name):
                            out.append(f"{rel}:{node.lineno}: import {a.name}")
                        module_aliases[a.asname or a.name] = a.name
            elif isinstance(node, ast.ImportFrom):
                mod = _resolve(name, path, node)
                if mod.split(".")[0] not in PACKAGES.values():
                    continue
                if not _module_allowed(name, mod):
                    out.append(f"{rel}:{node.lineno}: from {mod} import ...")
                for a in node.names:
                    full = f"{mod}.{a.name}"
                    if full in ours:  # a module: the package rule
                        if not _module_allowed(name, full):
                            out.append(f"{rel}:{node.lineno}: from {mod} import {a.name}")
                        module_aliases[a.asname or a.name] = full
                    elif is_private(a.name):
                        out.append(f"{rel}:{node.lineno}: from {mod} import {a.name}")
        own_classes = [n for n in ast.walk(tree) if isinstance(n, ast.ClassDef)]
        own_attrs = set().union(*(_class_privates(c) for c in own_classes)) if own_classes else set()
        judged: set[int] = set()
        for cls in own_classes:  # self._x / cls._x inside a class
            inherited = base_privates(cls, name, bound, set())
            mine = _class_privates(cls)
            for node in ast.walk(cls):
                if isinstance(node, ast.Attribute) and is_private(node.attr) and isinstance(node.value, ast.Name) \
                        and node.value.id in ("self", "cls") and id(node) not in judged:
                    judged.add(id(node))
                    if inherited is None and node.attr not in mine:
                        out.append(f"{rel}:{node.lineno}: {node.value.id}.{node.attr} (of a base class elsewhere)")
                    elif inherited and node.attr in inherited:
                        out.append(f"{rel}:{node.lineno}: {node.value.id}.{node.attr} (defined by a base class "
                                   "in another module)")
                    elif inherited is not None and node.attr not in mine and node.attr not in inherited:
                        out.append(f"{rel}:{node.lineno}: {node.value.id}.{node.attr} (not defined by its class)")
        for node in ast.walk(tree):
            if not (isinstance(node, ast.Attribute) and is_private(node.attr)) or node.attr in PUBLIC_UNDERSCORE \
                    or id(node) in judged:
                continue
            if isinstance(node.value, ast.Name) and node.value.id in module_aliases:
                target = module_aliases[node.value.id]
                if f"{target}.{node.attr}" in ours and _module_allowed(name, f"{target}.{node.attr}"):
                    continue
                out.append(f"{rel}:{node.lineno}: {node.value.id}.{node.attr} ({target})")
            elif node.attr not in own_attrs:
                out.append(f"{rel}:{node.lineno}: {ast.unparse(node.value)}.{node.attr}")
    return out


# ---------------------------------------------------------------------------------- import cycles
def import_graph(root: pathlib.Path = ROOT) -> dict[str, set[str]]:
    """Module -> the audited modules it imports anywhere in its source (deferred imports included)."""
    mods = modules(root)
    g = {}
    for name, path in mods.items():
        found: set[str] = set()
        for node in ast.walk(_parse(path)):
            if isinstance(node, ast.Import):
                found.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                mod = _resolve(name, path, node)
                found.add(mod)
                found.update(f"{mod}.{a.name}" for a in node.names)  # "from . import stencil"
        g[name] = {m for m in found if m in mods and m != name}
    return g


def cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan, iterative)."""
    index, low, on, stack, out = {}, {}, set(), [], []
    counter = 0
    for root in sorted(g):
        if root in index:
            continue
        work = [(root, iter(sorted(g.get(root, ()))))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        x = stack.pop()
                        on.discard(x)
                        comp.append(x)
                        if x == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
            elif w not in index:
                index[w] = low[w] = counter
                counter += 1
                stack.append(w)
                on.add(w)
                work.append((w, iter(sorted(g.get(w, ())))))
            elif w in on:
                low[v] = min(low[v], index[w])
    return out


# ---------------------------------------------------------------------------------- local imports
def local_project_imports(root: pathlib.Path = ROOT) -> list[str]:
    """Every import of an audited package's module made inside a function, as ``"file:line: import"``.

    Imports of other packages (a heavy optional dependency loaded when a path needs it) are not counted.
    """
    out = []
    for name, path in modules(root).items():
        tree = _parse(path)
        rel = path.relative_to(root)
        for fn in ast.walk(tree):
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(fn):
                if isinstance(node, ast.Import):
                    targets = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom):
                    targets = [_resolve(name, path, node)]
                else:
                    continue
                if any(t.split(".")[0] in PACKAGES.values() for t in targets):
                    out.append(f"{rel}:{node.lineno}: {ast.unparse(node)}")
    return sorted(set(out), key=lambda s: (s.split(":")[0], int(s.split(":")[1])))


# ---------------------------------------------------------------------------------- timing figures
def timing_figures(root: pathlib.Path = ROOT) -> list[str]:
    """Lines of ``.py``, ``.c`` and ``.h`` files of the audited packages with a duration (``TIMING``)."""
    out = []
    for folder in PACKAGES:
        for path in sorted((root / folder).rglob("*")):
            if path.suffix in (".py", ".c", ".h") and path.is_file():
                for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
                    if TIMING.search(line):
                        out.append(f"{path.relative_to(root)}:{i}: {line.strip()}")
    return out


def main(argv: list[str]) -> int:
    root = pathlib.Path(argv[1]).resolve() if len(argv) > 1 else ROOT
    over = over_ten_parameters(root)
    private = private_name_uses(root)
    cyc = cycles(import_graph(root))
    timing = timing_figures(root)
    local = local_project_imports(root)
    print(f"audit of {root}")
    print(f"functions over ten parameters: {len(over)}")
    for (f, fn), n in sorted(over.items()):
        print(f"  {f} {fn}: {n}")
    print(f"private names used across modules: {len(private)}")
    for line in private:
        print(f"  {line}")
    print(f"import cycles: {len(cyc)}")
    for c in cyc:
        print(f"  {' -> '.join(c)}")
    print(f"timing figures in code: {len(timing)}")
    for line in timing:
        print(f"  {line}")
    print(f"project imports inside functions: {len(local)}")
    for line in local:
        print(f"  {line}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
