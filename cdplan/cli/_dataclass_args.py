"""argparse options generated from a dataclass's fields, and the dataclass built back.

One option per field (``--rl-episodes`` for ``rl_episodes``, ``dest`` = the field name). The help
text is the field's ``metadata["help"]``, else its attribute docstring (a string literal right
after the field in the class body, read from the source with :mod:`ast`). Types map to options:

* ``int`` / ``float`` / ``str`` / ``pathlib.Path``: ``type=`` that type;
* ``bool``: ``--flag`` / ``--no-flag``;
* ``X | None``: as ``X``; the word ``none`` gives None;
* ``Literal["a", "b"]`` or ``metadata["choices"]``: ``choices=``;
* ``tuple[int, int]`` / ``tuple[float, ...]``: ``"0,4"`` (or ``"(0, 4)"``) -> ``(0, 4)``.

Per field, ``metadata["parse"]`` (a ``str -> value`` callable raising ``ValueError``) and
``metadata["metavar"]`` replace the generated ones; a command may also pass ``options={name:
{add_argument keyword: value}}`` to override anything (a ``type`` there also serves a field
type with no generated option, e.g. ``bytes``), ``flags={name: ("--alt", ...)}`` to keep
established flag names, ``prefix`` to nest a second dataclass's options (``fault_`` gives
``--fault-seed``, dest ``fault_seed``) and ``default_text={name: "..."}`` where the command, not
the field, supplies the default. An option that is not given is absent from
:meth:`DataclassOptions.given`, so :meth:`DataclassOptions.build` leaves it to ``base`` (a
preset) or the field default. Validation stays in the dataclass's ``__post_init__``; its
``ValueError`` becomes a one-line error, exit status 2. Imports only the standard library, so a
command's ``--help`` and argument errors never wait for torch (see docs/design-decisions.md).
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import itertools
import textwrap
import types
import typing
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, Generic, TypeVar

T = TypeVar("T")

#: argparse default of every generated option: tells "not given" from any real value.
_UNSET: Any = type("_Unset", (), {"__repr__": lambda self: "<unset>"})()


def attribute_docstrings(cls: type) -> dict[str, str]:
    """Field name -> the string literal right after its annotated assignment, over the MRO.

    Returns ``{}`` where the source is unavailable (e.g. a class built at runtime).
    """
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        try:
            source = textwrap.dedent(inspect.getsource(klass))
        except (OSError, TypeError):
            continue
        tree = ast.parse(source)
        body = next((n.body for n in tree.body if isinstance(n, ast.ClassDef)), [])
        for node, nxt in itertools.pairwise(body):
            if (
                isinstance(node, ast.AnnAssign)
                and isinstance(node.target, ast.Name)
                and isinstance(nxt, ast.Expr)
                and isinstance(nxt.value, ast.Constant)
                and isinstance(nxt.value.value, str)
            ):
                docs[node.target.id] = inspect.cleandoc(nxt.value.value)
    return docs


def format_value(value: Any) -> str:
    """A default as a user types it: tuples as ``0,4``, booleans as ``true``/``false``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, tuple):
        return ",".join(format_value(v) for v in value)
    return str(value)


class _FlagAction(argparse.BooleanOptionalAction):
    """``--flag`` / ``--no-flag``; keeps the help as given (Python 3.10's appends the default)."""

    def __init__(self, *args: Any, help: str | None = None, **kwargs: Any) -> None:
        super().__init__(*args, help=help, **kwargs)
        self.help = help


def _tuple_parser(item_types: tuple[Any, ...], metavar: str) -> Callable[[str], tuple[Any, ...]]:
    """``"0,4"`` -> ``(0, 4)``: a fixed length ``tuple[int, int]`` or any ``tuple[int, ...]``."""
    variadic = len(item_types) == 2 and item_types[1] is Ellipsis

    def parse(text: str) -> tuple[Any, ...]:
        parts = [p.strip() for p in text.strip().strip("()[]").split(",") if p.strip()]
        if not variadic and len(parts) != len(item_types):
            raise ValueError(f"expected {len(item_types)} comma-separated values ({metavar})")
        kinds = [item_types[0]] * len(parts) if variadic else list(item_types)
        return tuple(k(p) for k, p in zip(kinds, parts, strict=True))

    parse.__name__ = "tuple"  # argparse names the type in "invalid tuple value: '...'"
    return parse


def arg_type(parse: Callable[[str], T], name: str | None = None) -> Callable[[str], T]:
    """``parse`` as an argparse ``type``: its ``ValueError`` message becomes the error message.

    (argparse itself turns a ``ValueError`` into ``invalid NAME value: 'TEXT'``, dropping the
    message.) ``name``: the ``__name__`` argparse shows, default ``parse``'s own.
    """

    def parse_arg(text: str) -> T:
        try:
            return parse(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    parse_arg.__name__ = name or getattr(parse, "__name__", "value")
    return parse_arg


def _optional(parse: Callable[[str], Any]) -> Callable[[str], Any]:
    def parse_or_none(text: str) -> Any:
        return None if text.strip().lower() == "none" else parse(text)

    parse_or_none.__name__ = getattr(parse, "__name__", "value")
    return parse_or_none


#: Plain types and the metavar their options show.
_METAVARS: dict[Any, str] = {int: "N", float: "X", str: "TEXT", Path: "PATH"}


def _option_kwargs(
    f: dataclasses.Field[Any], hint: Any, override: Mapping[str, Any]
) -> dict[str, Any]:
    """``add_argument`` keywords for one field from its type hint, metadata and ``override``.

    ``override``: the command's keywords for this field, applied last; a ``type`` there stands
    in for a field type that has no generated option.
    """
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    optional = origin in (typing.Union, types.UnionType) and type(None) in args
    if optional:
        rest = [a for a in args if a is not type(None)]
        if len(rest) != 1:
            raise TypeError(f"{f.name}: unsupported union type {hint!r}")
        hint = rest[0]
        origin, args = typing.get_origin(hint), typing.get_args(hint)
    kw: dict[str, Any] = {}
    if hint is bool:
        kw["action"] = _FlagAction
    elif origin is typing.Literal:
        kw["choices"] = list(args)
        kw["type"] = type(args[0])
    elif origin is tuple:
        kw["metavar"] = ",".join(getattr(a, "__name__", "...").upper() for a in args)
        kw["type"] = _tuple_parser(args, kw["metavar"])
    elif hint in _METAVARS:
        kw["type"] = hint
        kw["metavar"] = _METAVARS[hint]
    elif "parse" not in f.metadata and "type" not in override:
        raise TypeError(
            f"{f.name}: no option for type {hint!r}; give metadata['parse'] or options type"
        )
    meta = f.metadata
    if "choices" in meta:
        kw["choices"] = list(meta["choices"])
    if "parse" in meta:
        kw["type"] = meta["parse"]
    if "metavar" in meta:
        kw["metavar"] = meta["metavar"]
    if optional and "type" in kw:
        kw["type"] = _optional(kw["type"])
    kw.update(override)
    if "choices" in kw and "metavar" not in meta and "metavar" not in override:
        kw.pop("metavar", None)  # argparse's {a,b,c}
    return kw


def _field_default(f: dataclasses.Field[Any]) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return dataclasses.MISSING


class DataclassOptions(Generic[T]):
    """The options of dataclass ``cls`` (every field but ``exclude``), added by :meth:`add_to`.

    ``show_defaults``: append ``(default: X)`` to each help text where the field has a default
    that is not None; ``default_text[name]`` is shown instead of field ``name``'s default (the
    command fills that default in itself). ``options``: per-field ``add_argument`` keywords
    applied last (e.g. a custom ``type``, ``help`` or ``metavar``). ``flags[name]``: the flag
    names of field ``name`` instead of the generated one. ``prefix``: put in front of every
    generated flag and ``dest`` (so two dataclasses with a field of the same name can share one
    parser); :meth:`given` and :meth:`build` use the plain field names.
    """

    def __init__(
        self,
        cls: type[T],
        *,
        exclude: Iterable[str] = (),
        show_defaults: bool = True,
        options: Mapping[str, Mapping[str, Any]] | None = None,
        flags: Mapping[str, Iterable[str]] | None = None,
        default_text: Mapping[str, str] | None = None,
        prefix: str = "",
    ) -> None:
        if not dataclasses.is_dataclass(cls):
            raise TypeError(f"cls: expected a dataclass, got {cls!r}")
        self.cls = cls
        excluded = set(exclude)
        self.fields = [f for f in dataclasses.fields(cls) if f.init and f.name not in excluded]
        names = {f.name for f in self.fields}
        for what, given in (("options", options), ("flags", flags), ("default_text", default_text)):
            unknown = sorted(set(given or {}) - names)
            if unknown:
                raise ValueError(f"{what}: not fields of {cls.__name__}: {unknown}")
        self.show_defaults = show_defaults
        self.options = dict(options or {})
        self.flags = {name: tuple(f) for name, f in (flags or {}).items()}
        self.default_text = dict(default_text or {})
        self.prefix = prefix

    def option_name(self, name: str) -> str:
        """The (first) flag of field ``name``: ``--``, the prefix and the name with dashes."""
        if name in self.flags:
            return self.flags[name][0]
        return "--" + (self.prefix + name).replace("_", "-")

    def dest(self, name: str) -> str:
        """The ``argparse.Namespace`` attribute of field ``name``."""
        return self.prefix + name

    def help_text(self, f: dataclasses.Field[Any], docs: Mapping[str, str]) -> str:
        """Help of one field, ``%`` escaped for argparse (which %-formats help strings)."""
        # a docstring's ``literal`` markup is for the API docs, not a terminal
        text = str(f.metadata.get("help") or docs.get(f.name) or "").replace("``", "")
        default = self.default_text.get(f.name, _field_default(f))
        if self.show_defaults and default is not dataclasses.MISSING and default is not None:
            shown = default if f.name in self.default_text else format_value(default)
            text = f"{text} (default: {shown})" if text else f"default: {shown}"
        return text.replace("%", "%%")

    def add_to(self, parser: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
        """Add one option per field to ``parser`` (or an argument group)."""
        hints = typing.get_type_hints(self.cls)
        docs = attribute_docstrings(self.cls)
        for f in self.fields:
            override = self.options.get(f.name, {})
            kw = _option_kwargs(f, hints[f.name], override)
            kw.update(dest=self.dest(f.name), default=_UNSET, help=self.help_text(f, docs))
            kw.update(override)  # again: the command's help wins over the generated one
            parser.add_argument(*self.flags.get(f.name, [self.option_name(f.name)]), **kw)

    def given(self, args: argparse.Namespace) -> dict[str, Any]:
        """The fields whose option was given on the command line, with their values."""
        return {
            f.name: getattr(args, self.dest(f.name))
            for f in self.fields
            if getattr(args, self.dest(f.name), _UNSET) is not _UNSET
        }

    def build(
        self,
        args: argparse.Namespace,
        *,
        base: Mapping[str, Any] | None = None,
        parser: argparse.ArgumentParser | None = None,
        **extra: Any,
    ) -> T:
        """``cls(**{**base, **given options, **extra})``.

        A ``ValueError`` of the dataclass whose message starts with a field name (``NAME: ...``,
        the project's rule) gets the field's flag added: ``altitude_m (--altitude): ...``. It is
        re-raised, or with ``parser`` printed as ``PROG: error: MESSAGE`` (one line) and exits
        with status 2.
        """
        try:
            return self.cls(**{**(base or {}), **self.given(args), **extra})
        except ValueError as exc:
            message = self._name_flag(str(exc))
            if parser is None:
                raise ValueError(message) from exc
            parser.exit(2, f"{parser.prog}: error: {message}\n")

    def _name_flag(self, message: str) -> str:
        name, sep, rest = message.partition(":")
        if sep and name in {f.name for f in self.fields}:
            return f"{name} ({self.option_name(name)}):{rest}"
        return message
