"""numpydoc validation of the public API's docstrings (as python-control's docstrings_test.py does).

Every public function, class, method and property of the modules in
:data:`CHECKED_PACKAGES` is run through :func:`numpydoc.validate.validate`,
and any error whose code is in :data:`CHECKED_CODES` fails the test. Public
means: named in the module's ``__all__`` (or, without ``__all__``, not starting
with ``_``) and defined in that module; for classes, the methods and
properties the class itself defines, except ``_private`` and dunder ones.
A dataclass documents its fields under ``Attributes`` (the numpydoc
convention for data records): for dataclasses, numpydoc's PR01 (which asks
for a ``Parameters`` section) is replaced by a check that every public field
is named under ``Attributes`` or ``Parameters``.

``CHECKED_PACKAGES`` is the whole library and ``viz``.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil

import pytest

numpydoc_validate = pytest.importorskip("numpydoc.validate")

#: Packages (every submodule included) and modules whose public API is checked.
CHECKED_PACKAGES = ["irod_mb", "viz"]

#: numpydoc error codes that fail the test.
CHECKED_CODES = {
    "GL08": "the object does not have a docstring",
    "SS01": "no summary found",
    "PR01": "parameters not documented",
    "PR02": "unknown parameters documented",
    "PR03": "wrong parameters order",
    "PR06": "parameter type uses a wrong name (e.g. 'integer' for 'int')",
    "RT02": "the first line of the Returns section should contain only the type when a name is not given",
    "YD01": "no Yields section found (generator)",
}


def _modules(names):
    for name in names:
        mod = importlib.import_module(name)
        yield mod
        if hasattr(mod, "__path__"):
            for info in pkgutil.walk_packages(mod.__path__, prefix=name + "."):
                if info.name.endswith("__main__"):  # running it would start the CLI
                    continue
                yield importlib.import_module(info.name)


def _public(mod):
    names = getattr(mod, "__all__", None)
    if names is None:
        names = [n for n in vars(mod) if not n.startswith("_")]
    for n in names:
        obj = getattr(mod, n, None)         # __all__ may name submodules
        if (inspect.isfunction(obj) or inspect.isclass(obj)) and obj.__module__ == mod.__name__:
            yield f"{mod.__name__}.{n}", obj


def _members(path, cls):
    for n, attr in vars(cls).items():
        if n.startswith("_"):
            continue
        if inspect.isfunction(attr) or isinstance(attr, (property, classmethod, staticmethod)):
            yield f"{path}.{n}"


def public_objects(packages=CHECKED_PACKAGES) -> list[str]:
    """Import paths of every public function, class, method and property of ``packages``."""
    out = set()
    for mod in _modules(packages):
        for path, obj in _public(mod):
            out.add(path)
            if inspect.isclass(obj):
                out.update(_members(path, obj))
    return sorted(out)


def _resolve(path: str):
    parts = path.split(".")
    obj, rest = importlib.import_module(parts[0]), parts[1:]
    for i in range(2, len(parts) + 1):      # longest importable module prefix, then attributes
        try:
            obj = importlib.import_module(".".join(parts[:i]))
            rest = parts[i:]
        except ImportError:
            break
    for name in rest:
        obj = getattr(obj, name)
    return obj


def _field_errors(cls) -> list[str]:
    """A dataclass documents its fields under Attributes (numpydoc's PR01 asks for Parameters)."""
    from numpydoc.docscrape import ClassDoc

    doc = ClassDoc(cls, config={"show_class_members": False})
    items = doc["Attributes"] + doc["Parameters"]
    named = {n.strip().lstrip("*") for item in items for n in item.name.split(",")}
    missing = sorted(f.name for f in dataclasses.fields(cls)
                     if f.name not in named and not f.name.startswith("_"))
    return [f"PR01: fields {missing} not documented under Attributes"] if missing else []


def _errors(path: str) -> list[str]:
    res = numpydoc_validate.validate(path)
    obj = _resolve(path)
    is_dataclass = inspect.isclass(obj) and dataclasses.is_dataclass(obj)
    errors = [f"{code}: {msg}" for code, msg in res["errors"]
              if code in CHECKED_CODES and not (is_dataclass and code == "PR01")]
    return errors + (_field_errors(obj) if is_dataclass else [])


OBJECTS = public_objects()


def test_there_is_something_to_check():
    assert len(OBJECTS) > 100
    assert "irod_mb.multibody.mechanism.Mechanism" in OBJECTS
    assert "irod_mb.multibody.kinematics.KinematicsMixin.update_kinematics" in OBJECTS


@pytest.mark.parametrize("path", OBJECTS)
def test_docstring(path):
    errors = _errors(path)
    assert not errors, f"{path}:\n  " + "\n  ".join(errors)


def test_the_validator_catches_the_checked_codes(tmp_path, monkeypatch):
    src = '''
import dataclasses


def undocumented(x):
    pass


def wrong(a, b):
    """Add.

    Parameters
    ----------
    b : int
        Second.
    c : int
        Not a parameter.
    """


@dataclasses.dataclass
class Record:
    """A record.

    Attributes
    ----------
    a : int
        Documented.
    """

    a: int
    b: int
'''
    (tmp_path / "docfixture_mod.py").write_text(src)
    monkeypatch.syspath_prepend(str(tmp_path))
    assert any(e.startswith("GL08") for e in _errors("docfixture_mod.undocumented"))
    codes = {e[:4] for e in _errors("docfixture_mod.wrong")}
    assert {"PR01", "PR02"} <= codes
    assert _errors("docfixture_mod.Record") == ["PR01: fields ['b'] not documented under Attributes"]
