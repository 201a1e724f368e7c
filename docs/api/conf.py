"""Sphinx configuration of scara-pin's API reference.

Build it from the repository's root with warnings as errors (as ``.ci/run`` does)::

    pip install -e ".[docs]"
    sphinx-build -W --keep-going -b html docs/api docs/api/_build/html

The pages of the modules are generated at build time (``sphinx.ext.autosummary`` with
``:recursive:`` over each layer's package) into ``docs/api/generated/``, which is
git-ignored: a module added or split in a layer is documented without editing the docs.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import sys
from pathlib import Path

import sphinx.ext.autosummary
from sphinx.util import logging

# Document this checkout's code, even when another checkout is installed in editable mode
# in the same environment (e.g. a clean clone built with the main tree's venv).
ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import scara_pin  # noqa: E402

project = "scara-pin"
author = "scara-pin developers"
copyright = "scara-pin developers"
version = release = scara_pin.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
]

templates_path = ["_templates"]
exclude_patterns = ["_build"]
html_theme = "alabaster"
html_static_path: list[str] = []
html_title = f"scara-pin {release} API reference"

# One page per module (templates/autosummary/module.rst): the module's docstring, tables of
# what it defines, then the full documentation of each public member.
autosummary_generate = True
autosummary_generate_overwrite = True
autosummary_imported_members = False
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_class_signature = "mixed"

# numpydoc renders the Parameters/Returns/... sections.  Its own per-class member tables
# would duplicate autodoc's ``:members:`` (and want stub pages of their own), so they are
# off; the module tables above do that job.
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = False


# --- Each object once, where it is defined --------------------------------------------
# An object is documented once, in the module that defines it (scara_pin.model.RobotModel);
# the packages re-export it (``__all__``) and the docstrings name it there
# (:class:`scara_pin.RobotModel`).  So autodoc ignores ``__all__`` for finding members (it
# takes the module's own definitions, ``:ignore-module-all:`` in the template) but skips a
# definition its module leaves out of ``__all__``; a module's page lists the public names it
# re-exports, linked to their definitions; and a cross-reference to a re-exported name
# resolves to the definition.


def _defined_at(obj) -> str | None:
    """``module.qualname`` of a class or function, None for anything else."""
    if inspect.isclass(obj) or inspect.isfunction(obj):
        module, qualname = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
        if isinstance(module, str) and isinstance(qualname, str):
            return f"{module}.{qualname}"
    return None


def _walk(obj, parts: list[str], start: int) -> str | None:
    """Follow the attributes ``parts[start:]`` from ``obj`` to a class or function."""
    for i in range(start, len(parts)):
        try:
            obj = getattr(obj, parts[i])
        except AttributeError:
            return None
        where = _defined_at(obj)
        if where:
            return ".".join([where, *parts[i + 1:]])
    return None


def _canonicals(target: str) -> list[str]:
    """Where the object that ``target`` names may be defined: looked up as attributes from
    ``scara_pin`` (``scara_pin.simulate`` is the function), then from the longest module
    prefix (``scara_pin.simulate.Plant``: names in the module's namespace)."""
    parts = target.split(".")
    if parts[0] != "scara_pin":
        return []
    found = [_walk(scara_pin, parts, 1)]
    for i in range(len(parts), 0, -1):
        module = sys.modules.get(".".join(parts[:i]))
        if module is not None:
            found.append(_walk(module, parts, i))
            break
    return list(dict.fromkeys(f for f in found if f))


def _reexported(module) -> list[str]:
    """The names of ``module.__all__`` defined elsewhere, as targets relative to ``module``."""
    package = module.__name__
    targets = []
    for name in getattr(module, "__all__", ()):
        obj = getattr(module, name, None)
        where = _defined_at(obj)
        if where is None and not name.startswith("__"):
            # a constant: the submodule that holds it, preferably one that exports it
            holders = sorted(
                (name not in getattr(mod, "__all__", ()), m.count("."), m)
                for m, mod in list(sys.modules.items())
                if m.startswith(package + ".") and getattr(mod, name, None) is obj
            )
            where = f"{holders[0][2]}.{name}" if holders else None
        if where and where != f"{package}.{name}":
            # relative to the current module, as autosummary asks
            targets.append(where.removeprefix(package + ".") if where.startswith(package + ".")
                           else where)
    return targets


def _list_reexports(app, what, name, obj, options, lines):
    """Append to a module's docstring the table of the public names it re-exports."""
    if what != "module":
        return
    targets = _reexported(obj)
    if targets:
        title = "Public names" if hasattr(obj, "__path__") else "Re-exported names"
        lines += ["", f".. rubric:: {title}", "", ".. autosummary::", ""]
        lines += [f"   ~{t}" for t in targets]
        lines.append("")


def _skip_outside_all(app, what, name, obj, skip, options):
    """Skip a module-level class or function that its module leaves out of ``__all__``."""
    where = _defined_at(obj)
    if skip or where is None or obj.__qualname__ != name:  # methods, attributes: as usual
        return None
    module = sys.modules.get(obj.__module__)
    public = getattr(module, "__all__", None)
    if public is not None and name not in public:
        return True
    return None


def _resolve_reexport(app, env, node, contnode):
    """Resolve ``scara_pin.RobotModel`` and the like to the defining module's entry."""
    if node.get("refdomain") != "py":
        return None
    target = node["reftarget"]
    candidates = [target]
    if node.get("py:module"):
        candidates.append(f"{node['py:module']}.{target}")
    domain = env.get_domain("py")
    for candidate in candidates:
        for canonical in _canonicals(candidate):
            if canonical != candidate:
                ref = domain.resolve_xref(env, node["refdoc"], app.builder, node["reftype"],
                                          canonical, node, contnode)
                if ref is not None:
                    return ref
    # A name written relative to another module of ours (``Plant.step`` in simulate's
    # docstring, ``controllers.sliding``): the one documented object it can be.
    matches = [name for name in domain.objects
               if name.startswith("scara_pin.") and name.endswith("." + target)]
    if len(matches) == 1:
        return domain.resolve_xref(
            env, node["refdoc"], app.builder, node["reftype"], matches[0], node, contnode
        )
    return None


# --- A module shadowed by a function of the same name ---------------------------------
# ``scara_pin.simulate`` is both a module and the function that the package re-exports over
# the module's name (``from .simulate import simulate``).  autosummary looks names up as
# attributes first, so it would write the function's page in place of the module's and the
# module (its docstring, ZeroController, control_ratio, ...) would be left out.  Here a name
# that is an imported module means the module.  The check below (every module has a page)
# fails the build if this ever stops working.
_import_by_name = sphinx.ext.autosummary._import_by_name


def _module_first(name, *args, **kwargs):
    obj, parent, modname = _import_by_name(name, *args, **kwargs)
    module = sys.modules.get(name)
    if module is not None and not inspect.ismodule(obj):
        return module, None, name
    return obj, parent, modname


sphinx.ext.autosummary._import_by_name = _module_first

PACKAGES = ("scara_pin", "scara_pin.controllers", "scara_pin.viz", "scara_pin.app")


def _check_every_module_documented(app, env):
    """Warn (an error under -W) about a module of the layers that got no page."""
    found = set(PACKAGES)
    for name in PACKAGES:
        package = importlib.import_module(name)
        found |= {m.name for m in pkgutil.walk_packages(package.__path__, prefix=name + ".")}
    documented = set(env.get_domain("py").modules)
    for name in sorted(found - documented):
        logging.getLogger(__name__).warning("module %s has no page in the API reference", name)


def setup(app):
    app.connect("autodoc-process-docstring", _list_reexports, priority=600)  # after numpydoc
    app.connect("autodoc-skip-member", _skip_outside_all)
    app.connect("missing-reference", _resolve_reexport)
    app.connect("env-check-consistency", _check_every_module_documented)
