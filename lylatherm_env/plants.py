"""A plant of your own, declared as expressions (issue 47; ``docs/own_plant.md``, ``docs/expressions.md``).

:class:`Plant` takes the drift ``f(x)`` and the reference ``x_d(t)`` as strings of the engine's
expression language or as SymPy expressions, and compiles them once, at construction, into the
engine's instruction tapes: the engine's stepper evaluates them on its own threads without
Python and without the GIL, like a compiled plant. Give it wherever a configuration field goes::

    pendulum = Plant("pendulum", states=["theta", "omega"],
                     drift=["omega", "-(g / l) * sin(theta) - c * omega"],
                     reference=["A * sin(t)", "A * cos(t)"], x0=[0.2, 0.0],
                     parameters={"g": (9.81, 0, 100), "l": (1.0, 0.1, 10), "c": (0.5, 0, 5), "A": (1, 0, 3)})
    simulate(plant=pendulum, c=0.8)                  # its parameters are configuration fields
    gymnasium.make("LyLATherm-v0", plant=pendulum)

A plant pickles as its expressions (so SB3's subprocesses and RLlib's workers get it), and a
TOML file declares one too (:meth:`Plant.from_toml`).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from lylatherm_env import _core

#: The keys of a plant's TOML file (and of :meth:`Plant.to_dict`).
TOML_KEYS = ("name", "states", "drift", "reference", "x0", "parameters", "drift_bound", "reference_bound",
             "reference_velocity_bound")


def _sympy_text(expression: Any) -> str:
    """A SymPy expression in the engine's language.

    SymPy's printer, with ``E``, floats and rationals spelled so that the engine reads them exactly.
    """
    from sympy.printing.str import StrPrinter

    class EnginePrinter(StrPrinter):  # type: ignore[misc]
        def _print_Exp1(self, _: Any) -> str:
            return "exp(1)"

        def _print_Float(self, value: Any) -> str:
            return repr(float(value))

        def _print_Rational(self, value: Any) -> str:
            return f"({value.p}/{value.q})"

        def _print_Half(self, _: Any) -> str:
            return "(1/2)"

    return str(EnginePrinter().doprint(expression))


def expression_text(where: str, expression: Any) -> str:
    """One expression as the engine's text: a string as it is, a number, or a SymPy expression.

    Raises:
        WrongTypeError: Anything else, naming ``where``.
    """
    if isinstance(expression, str):
        return expression
    if isinstance(expression, (int, float)) and not isinstance(expression, bool):
        return repr(float(expression))
    if type(expression).__module__.startswith("sympy"):
        return _sympy_text(expression)
    raise _core.WrongTypeError(
        f"{where} must be a string or a SymPy expression, got {type(expression).__name__} ({expression!r})")


def _state_name(index: int, state: Any) -> str:
    if isinstance(state, str):
        return state
    if type(state).__module__.startswith("sympy"):
        return str(state)
    raise _core.WrongTypeError(f"states[{index}] must be a name (a string or a SymPy symbol), got {state!r}")


def _expressions(what: str, expressions: Any, states: list[str]) -> list[str]:
    """``drift`` or ``reference``: a list in the states' order, or a dict by state name."""
    if isinstance(expressions, Mapping):
        keys = [_state_name(i, k) for i, k in enumerate(expressions)]
        missing = [s for s in states if s not in keys]
        extra = [k for k in keys if k not in states]
        if missing or extra:
            raise _core.ShapeError(
                f"{what} must have one expression per state ({', '.join(states)}): "
                + (f"missing {', '.join(missing)}" if missing else "")
                + ("; " if missing and extra else "")
                + (f"not states: {', '.join(extra)}" if extra else ""))
        by_name = dict(zip(keys, expressions.values()))
        return [expression_text(f"{what} of {s}", by_name[s]) for s in states]
    if isinstance(expressions, (str, bytes)) or not isinstance(expressions, Sequence):
        raise _core.WrongTypeError(
            f"{what} must be a list of expressions (one per state) or a dict by state name, "
            f"got {type(expressions).__name__}")
    return [expression_text(f"{what}[{i}]", e) for i, e in enumerate(expressions)]


def _parameters(parameters: Any) -> dict[str, Any]:
    if parameters is None:
        return {}
    if not isinstance(parameters, Mapping):
        raise _core.WrongTypeError(
            f"parameters must be a dict {{name: (default, low, high)}}, got {type(parameters).__name__}")
    out: dict[str, Any] = {}
    for key, value in parameters.items():
        name = _state_name(0, key) if not isinstance(key, str) else key
        out[name] = tuple(value) if isinstance(value, (list, tuple)) else value
    return out


class Plant(_core.Plant):
    """A plant ``x' = f(x) + u`` (``g = I``) and its reference ``x_d(t)``, declared as expressions.

    Args:
        name: What to call it (shown in errors and in the certificate's assumptions).
        states: The states' names, in order (strings or SymPy symbols); their number is ``n``
            (1 to 6, or 10: the dimensions the engine compiles declared plants at).
        drift: ``f(x)``: one expression per state, over the states and the parameters, as
            strings of the engine's language (``docs/expressions.md``) or SymPy expressions; a
            list in the states' order or a dict by state name.
        reference: ``x_d(t)``: one expression per state, over ``t`` and the parameters. The
            engine derives ``x_d'(t)`` itself.
        x0: The default initial state.
        parameters: ``{name: (default, low, high)}`` (or ``{name: default}``, unbounded): they
            become configuration fields of every configuration with this plant.
        drift_bound: A bound of ``|f|`` over ``|x| <= state_bound`` to use instead of the
            engine's interval arithmetic (the certificate lists it in ``assumptions``).
        reference_bound: Likewise for ``|x_d|`` over ``[0, t_f]``.
        reference_velocity_bound: Likewise for ``|x_d'|`` over ``[0, t_f]``.

    Raises:
        ExpressionError: An expression that does not compile or is not finite at ``x0`` or
            ``t = 0``: the message names the expression and the character.
        ShapeError: A wrong number of expressions, or of values in ``x0``.
        OutOfRangeError: A parameter's default outside its range; a dimension with no
            compiled size.
        UnknownNameError: A bad or reserved name.
    """

    def __new__(
        cls,
        name: str,
        states: Sequence[Any],
        drift: Any,
        reference: Any,
        x0: Sequence[float],
        parameters: Mapping[str, Any] | None = None,
        drift_bound: float | None = None,
        reference_bound: float | None = None,
        reference_velocity_bound: float | None = None,
    ) -> Plant:
        """Converts SymPy expressions and symbols to text, then compiles (see the class)."""
        if not isinstance(name, str):
            raise _core.WrongTypeError(f"name must be a string, got {type(name).__name__}")
        if isinstance(states, (str, bytes)) or not isinstance(states, Sequence):
            raise _core.WrongTypeError(f"states must be a list of names, got {type(states).__name__}")
        names = [_state_name(i, s) for i, s in enumerate(states)]
        x0_values = [float(v) for v in x0]
        return super().__new__(
            cls, name, names, _expressions("drift", drift, names), _expressions("reference", reference, names),
            x0_values, _parameters(parameters), drift_bound, reference_bound, reference_velocity_bound)

    def to_dict(self) -> dict[str, Any]:
        """The declaration as plain data (what :meth:`from_dict` and a TOML file hold)."""
        out: dict[str, Any] = {
            "name": self.name, "states": self.states, "drift": dict(zip(self.states, self.drift)),
            "reference": dict(zip(self.states, self.reference)), "x0": self.x0,
            "parameters": {k: [_finite_or_text(x) for x in v] for k, v in self.parameters.items()},
        }
        for key in ("drift_bound", "reference_bound", "reference_velocity_bound"):
            if getattr(self, key) is not None:
                out[key] = getattr(self, key)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "the plant") -> Plant:
        """A plant from :meth:`to_dict`'s data (the keys of :data:`TOML_KEYS`).

        Raises:
            UnknownNameError: An unknown or missing key, naming ``where``.
        """
        unknown = [k for k in data if k not in TOML_KEYS]
        if unknown:
            raise _core.UnknownNameError(
                f"{where}: unknown key {unknown[0]!r}: allowed {', '.join(TOML_KEYS)}")
        missing = [k for k in ("name", "states", "drift", "reference", "x0") if k not in data]
        if missing:
            raise _core.UnknownNameError(f"{where}: missing key {missing[0]!r} (a plant needs name, states, "
                                         "drift, reference and x0)")
        parameters = {k: (v if not isinstance(v, list) else tuple(_number(x) for x in v))
                      for k, v in (data.get("parameters") or {}).items()}
        return cls(data["name"], data["states"], data["drift"], data["reference"], data["x0"], parameters,
                   data.get("drift_bound"), data.get("reference_bound"), data.get("reference_velocity_bound"))

    @classmethod
    def from_toml(cls, path: str | Path) -> Plant:
        """A plant from a TOML file.

        The file holds ``name``, ``states``, ``x0``, tables ``[drift]`` and ``[reference]`` by
        state name (or lists), and ``[parameters]`` as ``name = [default, low, high]``; ``"inf"``
        and ``"-inf"`` are accepted for the ends of a range.
        """
        if sys.version_info >= (3, 11):
            import tomllib
        else:  # pragma: no cover - Python 3.10
            import tomli as tomllib
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except OSError as error:
            raise _core.UnknownNameError(f"plant file {str(path)!r}: {error.strerror}") from None
        except tomllib.TOMLDecodeError as error:
            raise _core.LyLAThermError(f"plant file {str(path)!r} is not valid TOML: {error}") from None
        return cls.from_dict(data, where=f"plant file {str(path)!r}")

    def to_toml(self) -> str:
        """The declaration as a TOML file (:meth:`from_toml` reads it back)."""

        def value(v: Any) -> str:
            if isinstance(v, str):
                return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
            if isinstance(v, (list, tuple)):
                return "[" + ", ".join(value(x) for x in v) + "]"
            return repr(v)

        data = self.to_dict()
        lines = [f"{k} = {value(data[k])}" for k in ("name", "states", "x0", "drift_bound", "reference_bound",
                                                     "reference_velocity_bound") if k in data]
        for table in ("drift", "reference", "parameters"):
            lines += ["", f"[{table}]"] + [f"{k} = {value(v)}" for k, v in data[table].items()]
        return "\n".join(lines) + "\n"


def _finite_or_text(value: float) -> float | str:
    """A range end as JSON and TOML hold it: a finite number, or ``"inf"`` / ``"-inf"``."""
    return value if math.isfinite(value) else ("inf" if value > 0 else "-inf")


def _number(value: Any) -> Any:
    """A TOML range end: a number, or ``"inf"`` / ``"-inf"``."""
    if isinstance(value, str) and value.strip().lower() in ("inf", "+inf", "-inf"):
        return float(value)
    return value
