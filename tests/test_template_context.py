"""test_template_context.py - issue 22: every template is given exactly what it reads, and reads nothing else.

Each template has its own context (codegen.emit.template_context): top-level values, and views of the
frozen dataclasses holding only the fields it reads. For every built-in mechanism (double, float and a
mirror assembly) and every template this checks, from the template's syntax tree (the template, what it
extends, includes and the macros it calls) and from a render that records every field it touches:
- the names the template reads are exactly the context's keys;
- every field of every view and dataclass given (and of the items of a list of them) is read;
- every field the template reads is given (StrictUndefined, and the syntax tree for untaken branches);
and that the templates compute nothing and no context carries the path of sigma.
"""
from __future__ import annotations

import dataclasses
import functools
from typing import Any

import jinja2
import jinja2.meta
import pytest
from jinja2 import nodes

from codegen.emit import generate, render, template_context as tc
from codegen.files.resources import templates
from codegen.spec import mechanism
from codegen.spec.mechanism import Options

BUILT_INS = ("rpdr", "fourbar", "slidercrank", "rrr3", "delta", "stewart")
VARIANTS = [(m, Options()) for m in BUILT_INS] + [(m, Options(real="float")) for m in BUILT_INS] + [
    ("rpdr", Options(assembly="mirror")), ("delta", Options(assembly="mirror"))]
TEMPLATES = [tpl for tpl, _ in render.TEMPLATE_FILES]


@functools.lru_cache(maxsize=None)
def contexts(name: str, options: Options) -> tuple[tc.Contexts, dict[str, str]]:
    """The Contexts generate.sources renders for (name, options), and the files it renders from them."""
    seen = []
    real_render = generate.render

    def spy(ctx):
        seen.append(ctx)
        return real_render(ctx)
    generate.render = spy
    try:
        files = generate.sources(mechanism.load(name), options)
    finally:
        generate.render = real_render
    assert len(seen) == 1 and isinstance(seen[0], tc.Contexts)
    return seen[0], files


# ---- the templates' syntax trees -----------------------------------------------------------------------

ENV = render.environment()


def _ast(name: str) -> nodes.Template:
    return ENV.parse(ENV.loader.get_source(ENV, name)[0])


def _macros(name: str) -> dict[str, nodes.Macro]:
    return {m.name: m for m in _ast(name).find_all(nodes.Macro)}


def _reading_trees(template: str) -> list[nodes.Node]:
    """The syntax trees whose names `template` reads from its context: itself, what it extends and
    includes, and the body of every macro it calls from a template it imports with context."""
    trees, seen, todo = [], set(), [template]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        ast = _ast(name)
        trees.append(ast)
        for node in ast.find_all((nodes.Extends, nodes.Include)):
            todo.append(node.template.value)
        for imp in ast.find_all(nodes.Import):
            assert imp.with_context, f"{name} imports {imp.template.value} without context"
            defined = _macros(imp.template.value)
            for call in ast.find_all(nodes.Call):
                if (isinstance(call.node, nodes.Getattr) and isinstance(call.node.node, nodes.Name)
                        and call.node.node.name == imp.target):
                    trees.append(nodes.Template([defined[call.node.attr]]))
    return trees


@functools.lru_cache(maxsize=None)
def names_read(template: str) -> frozenset[str]:
    """The context names `template` reads (globals such as range are the environment's, not the context's)."""
    read = set()
    for tree in _reading_trees(template):
        if isinstance(tree.body[0], nodes.Macro) and len(tree.body) == 1:
            macro = tree.body[0]
            args = {a.name for a in macro.args}
            read |= {n.name for n in macro.find_all(nodes.Name) if n.ctx == "load"} - args - _assigned(macro)
        else:
            read |= jinja2.meta.find_undeclared_variables(tree)
    return frozenset(read - set(ENV.globals))


def _assigned(node: nodes.Node) -> set[str]:
    return {n.name for n in node.find_all(nodes.Name) if n.ctx in ("store", "param")} | {"loop"}


@functools.lru_cache(maxsize=None)
def attributes_read(template: str) -> frozenset[tuple[str, str]]:
    """(name, attribute) of every `name.attribute` (or name["attribute"]) the template reads of a name."""
    out = set()
    for tree in _reading_trees(template):
        for node in tree.find_all(nodes.Getattr):
            if isinstance(node.node, nodes.Name):
                out.add((node.node.name, node.attr))
        for node in tree.find_all(nodes.Getitem):
            if isinstance(node.node, nodes.Name) and isinstance(node.arg, nodes.Const) \
                    and isinstance(node.arg.value, str):
                out.add((node.node.name, node.arg.value))
    return frozenset(out)


# ---- what a context gives, and what a render reads of it -----------------------------------------------

def _fields(value: Any) -> dict[str, Any] | None:
    """The fields of a view or dataclass value, by name; None for any other value."""
    if isinstance(value, tc.View):
        return value.given()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}
    return None


def given_paths(value: Any, path: str) -> set[str]:
    """Every field path under `value`: key.field, key[].field, key.field[].field, ..."""
    if isinstance(value, (list, tuple)):
        return set().union(*(given_paths(v, path + "[]") for v in value)) if value else set()
    fields = _fields(value)
    if fields is None:
        return set()
    out = set()
    for name, v in fields.items():
        out.add(f"{path}.{name}")
        out |= given_paths(v, f"{path}.{name}")
    return out


class Recorder:
    """A view or dataclass that logs the path of every field read of it."""

    def __init__(self, target: Any, path: str, log: set[str]) -> None:
        self._target, self._path, self._log = _fields(target), path, log

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_") or name not in self._target:
            raise AttributeError(name)
        self._log.add(f"{self._path}.{name}")
        return recorded(self._target[name], f"{self._path}.{name}", self._log)


def recorded(value: Any, path: str, log: set[str]) -> Any:
    if isinstance(value, list):
        return [recorded(v, path + "[]", log) for v in value]
    if isinstance(value, tuple):
        return tuple(recorded(v, path + "[]", log) for v in value)
    return Recorder(value, path, log) if _fields(value) is not None else value


def _cases():
    for name, options in VARIANTS:
        for tpl in TEMPLATES:
            # the quick tier checks every built-in's default build; float and mirror builds (a generation each)
            # are left to make test
            marks = () if options == Options() else (pytest.mark.slow,)
            yield pytest.param(name, options, tpl, id=f"{name}-{options.real}-{options.assembly}-{tpl}", marks=marks)


# ---- the tests --------------------------------------------------------------------------------------------

def test_every_template_file_has_one_context_function():
    assert set(tc.CONTEXTS) == set(TEMPLATES)
    ctx, _ = contexts("rpdr", Options())
    assert set(ctx.templates) == set(TEMPLATES)


@pytest.mark.parametrize("name,options,tpl", list(_cases()))
def test_template_is_given_exactly_what_it_reads(name, options, tpl):
    ctxs, files = contexts(name, options)
    ctx = ctxs.templates[tpl]
    template = tpl.format(sigma=ctxs.path)

    # the names read are the keys given, neither more nor fewer
    read = names_read(template)
    assert set(ctx) - read == set(), f"{template}: given but never read"
    assert read - set(ctx) == set(), f"{template}: read but not given"

    # every field read by name is a field given (this covers the branches this mechanism does not take)
    for key, attr in attributes_read(template):
        fields = _fields(ctx.get(key))
        if fields is not None:
            assert attr in fields, f"{template} reads {key}.{attr}, which its context does not give"

    # a render that logs every field read: it renders the same text, and every field given is read
    log: set[str] = set()
    text = ENV.get_template(template).render({k: recorded(v, k, log) for k, v in ctx.items()})
    out = dict((t, o) for t, o in render.TEMPLATE_FILES)[tpl].format(name=ctxs.name)
    assert text == files[out]
    statically = {f"{key}.{attr}" for key, attr in attributes_read(template)}
    unread = {p for k, v in ctx.items() for p in given_paths(v, k)} - log - statically
    assert unread == set(), f"{template}: fields given but never read"


def test_every_context_value_is_a_value_or_a_view():
    """Templates compute nothing: each context holds ready values (text, numbers, flags, lists of them)
    and views; no function, no mechanism object, no dataclass of facts the template reads only part of."""
    def ok(v: Any) -> bool:
        if isinstance(v, (str, int, bool)):
            return True
        if isinstance(v, (list, tuple)):
            return all(ok(x) for x in v)
        fields = _fields(v)
        return fields is not None and all(ok(x) for x in fields.values())
    ctxs, _ = contexts("stewart", Options())
    for tpl, ctx in ctxs.templates.items():
        bad = [k for k, v in ctx.items() if not ok(v)]
        assert bad == [], f"{tpl}: {bad}"


def test_no_context_carries_the_path_of_sigma():
    """render() picks the templates of the derivation's path; no template is told the path."""
    for name in ("rpdr", "stewart"):
        ctxs, _ = contexts(name, Options())
        assert ctxs.path in ("closed", "newton")
        for ctx in ctxs.templates.values():
            assert not {"sigma_path", "path", "sigma_kind"} & set(ctx)
            assert ctxs.path not in [v for v in ctx.values() if isinstance(v, str)]
    assert {contexts(n, Options())[0].path for n in BUILT_INS} == {"closed", "newton"}


ARITHMETIC = (nodes.Add, nodes.Sub, nodes.Mul, nodes.Div, nodes.FloorDiv, nodes.Mod, nodes.Pow, nodes.Concat,
              nodes.Neg, nodes.Pos)


def test_templates_compute_nothing():
    """No arithmetic and no string building in any template: every number and text is given ready."""
    paths = sorted(templates().glob("*.j2"))
    assert len(paths) > len(TEMPLATES)
    offenders = [f"{p.name}:{node.lineno}: {type(node).__name__}" for p in paths
                 for node in _ast(p.name).find_all(ARITHMETIC)]
    assert offenders == []


def test_a_view_gives_only_its_fields():
    sizes = tc.Sizes(*range(1, 1 + len(dataclasses.fields(tc.Sizes))))
    v = tc.view(sizes, "n", "n_full")
    assert (v.n, v.n_full) == (sizes.n, sizes.n_full) and v.given() == {"n": sizes.n, "n_full": sizes.n_full}
    with pytest.raises(AttributeError):
        _ = v.n_state
    with pytest.raises(AttributeError):
        tc.view(sizes, "n", "no_such_field")
    with pytest.raises(AttributeError):
        v.n = 3
    with pytest.raises(jinja2.UndefinedError):
        ENV.from_string("{{ sizes.n_state }}").render(sizes=v)
