"""Every callable of the facade (`modalctl.__all__`) has a numpydoc docstring.

A function needs a summary line, a Parameters section naming each of its
parameters (when it takes any), a Returns section and an Examples section
(unless NO_EXAMPLES says why not). A class needs a summary line and, when its
constructor takes parameters, a Parameters section, or for a record built by
modalctl (a dataclass) an Attributes section, naming each of them. See Also
entries must name existing objects. Sections are found by their headings (a
title underlined with dashes; numpydoc is not a dependency). Failures list
every offender at once.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import re

import pytest

import modalctl

# Skip-list for names whose docstrings are being rewritten on other branches
# (the split of analysis/frequency.py and analysis/plots.py, and modalctl/paper):
# when a merge brings in a name that fails, it may wait here until its branch
# fixes it; the lead empties this list after merging. Today every name passes.
# An entry must still fail the check, so the list cannot outlive the fix.
PENDING: set[str] = set()

# Functions whose docstrings have no Examples section, each with the reason.
NO_EXAMPLES = {
    # modalctl/paper (excluded from this branch): the paper helper or the lead
    # adds an example writing to a temporary folder, then removes this entry.
    "design_report": "writes a report folder; no example yet",
}

_HEADING = re.compile(r"^([A-Z][A-Za-z ]+)\n-{3,}\s*$", re.M)
_ENTRY = re.compile(r"^(\*{0,2}[A-Za-z_][\w, *]*?)\s*(?::.*)?$")


def _sections(doc: str) -> dict[str, list[str]]:
    """Section title -> the names its entries document (numpydoc layout)."""
    out: dict[str, list[str]] = {}
    heads = list(_HEADING.finditer(doc))
    for i, head in enumerate(heads):
        body = doc[head.end():heads[i + 1].start() if i + 1 < len(heads) else len(doc)]
        names = []
        for line in body.splitlines():
            if line and not line[0].isspace():
                m = _ENTRY.match(line)
                if m:
                    names += [n.strip() for n in m.group(1).split(",")]
        out[head.group(1)] = names
    return out


def _parameters(obj) -> list[str]:
    """The parameter names a user passes (self, private ``_`` fields and
    BaseException's *args excluded)."""
    if inspect.isclass(obj):
        if issubclass(obj, BaseException) and obj.__init__ is BaseException.__init__:
            return []
        if getattr(obj, "_is_protocol", False):
            return []  # a Protocol is not instantiated
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return []
    return [("*" if p.kind is p.VAR_POSITIONAL else "**" if p.kind is p.VAR_KEYWORD else "")
            + p.name for p in sig.parameters.values()
            if p.name != "self" and not p.name.startswith("_")]


def problems(name: str, obj) -> list[str]:
    doc = inspect.getdoc(obj) if not inspect.isclass(obj) else inspect.cleandoc(obj.__doc__ or "")
    if not doc or not doc.splitlines()[0].strip():
        return [f"{name}: no docstring summary"]
    sections = _sections(doc)
    found = []
    params = _parameters(obj)
    if inspect.isclass(obj):
        where = ("Parameters", "Attributes") if dataclasses.is_dataclass(obj) else ("Parameters",)
    else:
        where = ("Parameters", "Other Parameters")
        if "Returns" not in sections and "Yields" not in sections:
            found.append(f"{name}: no Returns section")
    if params:
        if not any(s in sections for s in where):
            found.append(f"{name}: no {' or '.join(where)} section")
        else:
            documented = {n.lstrip("*") for s in where for n in sections.get(s, [])}
            missing = [p for p in params if p.lstrip("*") not in documented]
            if missing:
                found.append(f"{name}: {' / '.join(where)} does not name {', '.join(missing)}")
    return found


def _callables() -> dict[str, object]:
    return {name: getattr(modalctl, name) for name in modalctl.__all__
            if callable(getattr(modalctl, name)) and not inspect.ismodule(getattr(modalctl, name))}


def test_the_checker_finds_missing_sections():
    def bare(x, y=1):
        """Summary only."""

    def partial(x, *args, key=None):
        """Summary.

        Parameters
        ----------
        x : float
            A value.
        *args
            More.

        Returns
        -------
        float
        """

    def good(x, y):
        """Summary.

        Parameters
        ----------
        x, y : float
            Values.

        Returns
        -------
        float
        """
    assert problems("bare", bare) == ["bare: no Returns section", "bare: no Parameters or "
                                      "Other Parameters section"]
    assert problems("partial", partial) == ["partial: Parameters / Other Parameters does not "
                                            "name key"]
    assert problems("good", good) == []
    assert problems("none", lambda: None) == ["none: no docstring summary"]


def test_the_facade_has_callables_to_check():
    names = _callables()
    assert {"imsc", "mimsc", "Structure", "DesignError", "simulate"} <= set(names)
    assert len(names) >= 70


def test_every_public_callable_has_a_numpydoc_docstring():
    bad = [p for name, obj in _callables().items() if name not in PENDING
           for p in problems(name, obj)]
    if bad:
        pytest.fail("public names whose docstrings lack numpydoc sections:\n"
                    + "\n".join(bad), pytrace=False)


def _see_also(doc: str) -> list[str]:
    """The names listed under See Also (``name``, ``a, b : text``)."""
    m = re.search(r"^See Also\n-{3,}\n(.*?)(?=\n\n[A-Z][A-Za-z ]+\n-{3,}|\Z)", doc, re.S | re.M)
    if not m:
        return []
    return [name.strip() for line in m.group(1).splitlines()
            if line and not line[0].isspace() for name in line.split(" : ")[0].split(",")]


def _resolves(dotted: str) -> bool:
    """`dotted` names an attribute of modalctl's facade, or of an importable module."""
    head, *rest = dotted.split(".")
    if hasattr(modalctl, head):
        obj = getattr(modalctl, head)
    else:
        try:
            obj = importlib.import_module(head)
        except ImportError:
            return False
    for part in rest:
        if not hasattr(obj, part):
            return False
        obj = getattr(obj, part)
    return True


def test_see_also_entries_name_existing_objects():
    assert _see_also("S.\n\nSee Also\n--------\na, b : x\n    y\nc\n\nNotes\n-----\nz") == [
        "a", "b", "c"]
    assert _resolves("modalctl.imsc") and _resolves("control.StateSpace.poles")
    assert not _resolves("no_such_name") and not _resolves("imsc.nothing")
    bad = [f"{name}: {entry}" for name, obj in _callables().items()
           for entry in _see_also(inspect.cleandoc(obj.__doc__ or "")) if not _resolves(entry)]
    assert not bad, f"See Also entries that name nothing: {bad}"


def test_every_public_function_has_examples():
    functions = {name: obj for name, obj in _callables().items() if not inspect.isclass(obj)}
    missing = sorted(name for name, obj in functions.items() if name not in NO_EXAMPLES
                     and "Examples" not in _sections(inspect.getdoc(obj) or ""))
    assert not missing, f"public functions without an Examples section: {missing}"
    stale = sorted(name for name in NO_EXAMPLES if name not in functions
                   or "Examples" in _sections(inspect.getdoc(functions[name]) or ""))
    assert not stale, f"remove from NO_EXAMPLES (they have examples now or are gone): {stale}"


def test_the_pending_list_holds_only_names_that_still_fail():
    """Once a branch fixes a pending docstring, its name leaves PENDING."""
    callables = _callables()
    fixed = sorted(name for name in PENDING
                   if name not in callables or not problems(name, callables[name]))
    assert not fixed, f"remove from PENDING (they pass now or are gone): {fixed}"
