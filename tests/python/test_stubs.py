"""The type stubs describe the module as it is: every name, method and keyword."""

import ast
import inspect
from pathlib import Path

import colonray
import colonray._native as native

STUB = Path(colonray.__file__).with_name("__init__.pyi")
# Helper types of the stub that exist only for type checkers.
STUB_ONLY = {"Frame", "Mesh", "Timing", "StageRun", "StrPath", "SceneValue"}


def stub_tree():
    return ast.parse(STUB.read_text())


def test_the_stub_names_exactly_the_public_api():
    tree = stub_tree()
    names = {n.name for n in tree.body if isinstance(n, (ast.ClassDef, ast.FunctionDef))}
    names |= {t.id for n in tree.body if isinstance(n, (ast.Assign, ast.AnnAssign))
              for t in (n.targets if isinstance(n, ast.Assign) else [n.target]) if isinstance(t, ast.Name)}
    assert names - STUB_ONLY - {"__version__"} == set(colonray.__all__)
    public = {n for n in dir(native) if not n.startswith("_")}
    assert public == set(colonray.__all__)


def keywords(doc: str, name: str) -> list:
    """Argument names of a pybind11 signature line "name(arg: type = ..., ...) -> ..."."""
    line = next(l for l in doc.splitlines() if l.startswith(name + "("))
    inner = line[len(name) + 1:line.rindex(") ->")]
    args, depth, current = [], 0, ""
    for ch in inner:
        depth += ch in "([{"
        depth -= ch in ")]}"
        if ch == "," and depth == 0:
            args.append(current)
            current = ""
        else:
            current += ch
    if current.strip():
        args.append(current)
    return [a.split(":")[0].strip() for a in args if a.split(":")[0].strip() != "self"]


def test_every_stub_method_exists_with_the_same_keywords():
    for cls in (n for n in stub_tree().body if isinstance(n, ast.ClassDef) and n.name not in STUB_ONLY):
        runtime = getattr(colonray, cls.name)
        for fn in (n for n in cls.body if isinstance(n, ast.FunctionDef)):
            if fn.name.startswith("__") and fn.name != "__init__":
                assert hasattr(runtime, fn.name), f"{cls.name}.{fn.name}"
                continue
            member = getattr(runtime, fn.name)
            if isinstance(member, property) or fn.decorator_list and any(
                    getattr(d, "id", "") == "property" for d in fn.decorator_list):
                assert isinstance(inspect.getattr_static(runtime, fn.name), property), f"{cls.name}.{fn.name}"
                continue
            if issubclass(runtime, BaseException):
                continue
            stub_args = [a.arg for a in fn.args.args if a.arg != "self"]
            if fn.args.kwonlyargs:  # pybind11 shows py::kw_only() as a "*" argument
                stub_args += ["*"] + [a.arg for a in fn.args.kwonlyargs]
            doc = member.__doc__ or ""
            if fn.name == "__init__" and "Overloaded" not in doc and stub_args:
                assert keywords(doc, "__init__") == stub_args, f"{cls.name}.__init__"
            elif fn.name != "__init__":
                assert keywords(doc, fn.name) == stub_args, f"{cls.name}.{fn.name}"
    for fn in (n for n in stub_tree().body if isinstance(n, ast.FunctionDef)):
        assert keywords(getattr(colonray, fn.name).__doc__, fn.name) == [a.arg for a in fn.args.args], fn.name


def test_everything_public_has_a_docstring():
    for name in colonray.__all__:
        obj = getattr(colonray, name)
        assert (obj.__doc__ or "").strip(), name
        if inspect.isclass(obj) and not issubclass(obj, BaseException):
            for member, value in vars(obj).items():
                if not member.startswith("_"):
                    assert (value.__doc__ or "").strip(), f"{name}.{member}"
