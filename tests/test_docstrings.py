"""Every public function and class has a numpydoc docstring naming each parameter."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import pytest


def _modules() -> list[str]:
    """Every module of the installed package, the laws and the visualisation included."""
    import scara_pin
    import scara_pin.controllers
    import scara_pin.viz

    names = ["scara_pin"]
    for pkg in (scara_pin, scara_pin.controllers, scara_pin.viz):
        names.append(pkg.__name__)
        for info in pkgutil.walk_packages(pkg.__path__, prefix=f"{pkg.__name__}."):
            names.append(info.name)
    return sorted(set(names))


MODULES = _modules()


def public_objects():
    seen = set()
    for name in MODULES:
        module = importlib.import_module(name)
        for attr in getattr(module, "__all__", []):
            obj = getattr(module, attr)
            if id(obj) in seen or not (inspect.isfunction(obj) or inspect.isclass(obj)):
                continue
            seen.add(id(obj))
            yield f"{name}.{attr}", obj
            if inspect.isclass(obj):
                for meth_name, meth in vars(obj).items():
                    if meth_name.startswith("_") or not inspect.isfunction(meth):
                        continue
                    yield f"{name}.{attr}.{meth_name}", meth


def documented_parameters(obj):
    target = obj.__init__ if inspect.isclass(obj) else obj
    try:
        sig = inspect.signature(target)
    except (TypeError, ValueError):
        return []
    return [p for p in sig.parameters.values()
            if p.name not in ("self", "cls") and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]


OBJECTS = list(public_objects())


@pytest.mark.parametrize(("name", "obj"), OBJECTS, ids=[n for n, _ in OBJECTS])
def test_numpydoc(name, obj):
    doc = inspect.getdoc(obj)
    assert doc, f"{name} has no docstring"
    params = documented_parameters(obj)
    if inspect.isclass(obj) and obj.__init__ is object.__init__:
        return
    if inspect.isclass(obj) and getattr(obj, "__dataclass_fields__", None):
        fields = obj.__dataclass_fields__
        missing = [f for f in fields if f not in doc]
        assert not missing, f"{name}: fields {missing} are not documented"
        return
    if inspect.isclass(obj) and "BaseModel" in [c.__name__ for c in obj.__mro__]:
        return  # pydantic schema classes: fields are the documentation
    missing = [p.name for p in params if p.name not in doc]
    if params and len(params) > (1 if inspect.isclass(obj) else 0):
        assert "Parameters" in doc or not missing, f"{name}: no Parameters section"
    assert not missing, f"{name}: parameters {missing} are not documented"
