"""One function compiled from declared expressions: the fast path of a step.

The observation, the reward terms, the cost terms and ``info`` are declared entry by entry
(:mod:`~lylatherm_env.tasks.observations`, :mod:`~lylatherm_env.tasks.rewards`,
:mod:`~lylatherm_env.tasks.costs`, :mod:`~lylatherm_env.tasks.info_entries`), each with its value
as a Python expression over named inputs. :func:`compile_function` turns such a list into one
function, the technique of ``collections.namedtuple`` and ``dataclasses``: a step then evaluates
every entry in one call, reading each input once, instead of calling one small function per
entry. The declarations stay the only place a formula is written; the generated source is kept
on the result (:attr:`Compiled.source`) for whoever wants to read it.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import CodeType
from typing import Any


@functools.lru_cache(maxsize=256)
def _code(source: str, name: str) -> CodeType:
    """The code of a function's source (compiled once per source: a task's many copies share it)."""
    return compile(source, f"<lylatherm_env.tasks.compiled {name}>", "exec")


class Compiled:
    """A function compiled from source lines, that pickles by compiling them again.

    Attributes:
        function: the compiled function (call it directly: the step's path).
        source: its Python source.
    """

    __slots__ = ("function", "name", "parameters", "body", "namespace", "source")

    def __init__(self, name: str, parameters: Sequence[str], body: Sequence[str],
                 namespace: Mapping[str, Any]) -> None:
        self.name, self.parameters, self.body = name, tuple(parameters), tuple(body)
        self.namespace = dict(namespace)
        self.source = f"def {name}({', '.join(self.parameters)}):\n" + "".join(f"    {line}\n" for line in self.body)
        scope = dict(self.namespace)
        exec(_code(self.source, name), scope)  # noqa: S102
        self.function: Callable[..., Any] = scope[name]

    def __reduce__(self) -> tuple[Any, ...]:
        return Compiled, (self.name, self.parameters, self.body, self.namespace)

    def __repr__(self) -> str:
        return f"Compiled({self.name}({', '.join(self.parameters)}))"


@dataclass(frozen=True)
class Block:
    """Source lines that compute named values.

    The expression of their result, and the globals they name. A block compiles on its own
    (:meth:`function`), or joins others in one function (:func:`join`).
    """

    lines: tuple[str, ...]
    result: str
    namespace: Mapping[str, Any] = field(default_factory=dict)

    def function(self, name: str, parameters: Sequence[str]) -> Compiled:
        """``def name(parameters): lines; return result``."""
        return compile_function(name, parameters, [*self.lines, f"return {self.result}"], self.namespace)


#: ``report.<field>`` in an expression.
_REPORT_FIELD = re.compile(r"\breport\.([A-Za-z_]\w*)")


def read_report_once(lines: Sequence[str]) -> list[str]:
    """Lines with every report field read once.

    ``lines`` with every ``report.<field>`` read once, into a local ``report_<field>``, before
    them (a report's fields are computed on each read).
    """
    fields = list(dict.fromkeys(m.group(1) for line in lines for m in _REPORT_FIELD.finditer(line)))
    return [*(f"report_{name} = report.{name}" for name in fields),
            *(_REPORT_FIELD.sub(r"report_\1", line) for line in lines)]


def merged(*namespaces: Mapping[str, Any]) -> dict[str, Any]:
    """One namespace of several; a name they bind to different objects raises ``ValueError``."""
    out: dict[str, Any] = {}
    for namespace in namespaces:
        for name, value in namespace.items():
            if name in out and out[name] is not value:
                raise ValueError(f"two blocks bind {name!r} to different values")
            out[name] = value
    return out


def compile_function(name: str, parameters: Sequence[str], body: Sequence[str],
                     namespace: Mapping[str, Any] | None = None) -> Compiled:
    """A function compiled from its source lines.

    ``def name(parameters): body`` compiled with the globals ``namespace`` (the constants and
    helpers the expressions name).
    """
    return Compiled(name, parameters, body, namespace or {})


def dict_display(items: Sequence[tuple[str, str]]) -> str:
    """The source of a dict display ``{"key": expression, ...}``."""
    return "{" + ", ".join(f"{key!r}: {expression}" for key, expression in items) + "}"


def weighted_terms(prefix: str, total: str, terms: Sequence[tuple[str, str]], weights: Mapping[str, float],
                   namespace: Mapping[str, Any]) -> Block:
    """Named terms and their weighted sum.

    Named terms and their weighted sum: every ``(name, expression)`` of ``terms`` into a local
    ``{prefix}_term_{name}``, all of them as the dict ``{prefix}_terms`` (in their order), and
    ``total = 0.0 + w_1 term_1 + ...`` over the terms ``weights`` names, in the terms' order: the
    sum a loop from ``0.0`` gives, so the same bits. The weights join ``namespace`` as
    ``{prefix}_weight_{name}``; the block's result is ``(total, {prefix}_terms)``.
    """
    weighted = [name for name, _ in terms if name in weights]
    total_source = " + ".join(["0.0", *(f"{prefix}_weight_{name} * {prefix}_term_{name}" for name in weighted)])
    return Block(
        (*(f"{prefix}_term_{name} = {expression}" for name, expression in terms),
         f"{total} = {total_source}",
         f"{prefix}_terms = " + dict_display([(name, f"{prefix}_term_{name}") for name, _ in terms])),
        f"{total}, {prefix}_terms",
        {**namespace, **{f"{prefix}_weight_{name}": weights[name] for name in weighted}})


__all__ = ["Block", "Compiled", "compile_function", "dict_display", "merged", "read_report_once", "weighted_terms"]
