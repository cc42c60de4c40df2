"""The ``info`` of a step, declared entry by entry, like the reward terms.

Each :class:`InfoEntry` says what it is, when a task carries it and how it is read off the
interval (an expression over the engine's report and what the task derived from it,
:data:`INPUTS`). The task compiles the entries it carries, in the order of :data:`ENTRIES`, into
one function that builds ``info`` (:func:`info_function`), and the table of the env's docstring
is generated from the same list (``scripts/tools/generate_stubs.py``; ``tests/test_stubs.py`` checks
it). Values are floats for one run and arrays for a batch.

When an entry is present:

- ``"always"``: on every step;
- ``"ingredient"``: when one of its scenario ingredients is active, as the engine reports them
  (``Certificate.ingredients``; the names of ``docs/model.md`` section 8.4);
- ``"extended"``: under ``certificate_scope="extended"``;
- ``"diverged"``: only on the step in which the loop diverged (the keys of every other step are
  the same, so Gymnasium's vector envs can aggregate them).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from lylatherm_env.tasks.compiled import Block, Compiled, dict_display

#: What an entry's expression may name: the engine's interval report, whether the approximation
#: blew up, every reward term's value, the cost and every cost term's value.
INPUTS = ("report", "blown_up", "reward_terms", "cost", "cost_terms")


@dataclass(frozen=True)
class InfoEntry:
    """One entry of ``info``.

    Its key, what it means, its value as a Python expression over :data:`INPUTS`, and when
    it is present (``"always"``, ``"ingredient"`` with ``ingredients``, ``"extended"`` or
    ``"diverged"``; see the module).
    """

    name: str
    meaning: str
    expression: str
    when: str = "always"
    ingredients: tuple[str, ...] = ()


def _entry(name: str, meaning: str, when: str = "always", ingredients: tuple[str, ...] = ()) -> InfoEntry:
    """An entry that is the report's field of the same name."""
    return InfoEntry(name, meaning, f"report.{name}", when, ingredients)


def _fields(**keys: str) -> str:
    """A dict of report fields: ``{key: report.field}``."""
    return dict_display([(key, f"report.{field}") for key, field in keys.items()])


#: Every entry, in the order ``info`` holds them.
ENTRIES: tuple[InfoEntry, ...] = (
    _entry("time", "the time at the interval's end (s)"),
    _entry("k_t", "the applied ``kT`` (after the shield)"),
    _entry("k_t_requested", "the ``kT`` the action asked for"),
    _entry("shielded", "the shield lowered the requested ``kT``"),
    _entry("admissible", "the applied action lies in the certificate's admissible set: the necessary part "
           "of the gain condition only, no guarantee by itself"),
    _entry("certificate_level", "which level of the theorem holds for the applied action: 0 inadmissible, "
           "1 necessary-only (nothing is guaranteed), 2 certified (``lylatherm_env.certificate.LEVELS``; "
           "``docs/model.md`` section 3.2)"),
    InfoEntry("law", "the applied law: a dict of ``c0``, ``cx``, ``ctheta``, ``ce``",
              _fields(c0="c0", cx="cx", ctheta="ctheta", ce="ce")),
    _entry("rms_e", "RMS of ``|e|`` over the interval"),
    _entry("rms_f", "RMS of ``|f - Phi|`` over the interval"),
    _entry("episode_rms_e", "RMS of ``|e|`` over the episode so far"),
    _entry("episode_rms_f", "RMS of ``|f - Phi|`` over the episode so far"),
    _entry("mean_temperature", "the interval's mean temperature ``T``"),
    _entry("max_temperature", "the interval's largest temperature ``T``"),
    _entry("clamps", "post-step clamps in the interval"),
    _entry("projected_steps", "inner steps in which a projection acted"),
    _entry("theta_norm", "``|theta|`` at the interval's end"),
    _entry("gain_margin", "``b0 - b2`` of the gain condition for the applied action (holds when positive; "
           "``docs/model.md`` section 3)"),
    _entry("step_margin", "``1 - dt g`` with the law coefficient at its a-priori bound (holds when positive)"),
    _entry("step_margin_measured",
           "``1 - dt g`` with the largest law coefficient measured over the interval"),
    InfoEntry("approximation_blown_up", "the interval's RMS of ``|f - Phi|`` is above "
              "``Task.approximation_limit``", "blown_up"),
    InfoEntry("reward_terms", "every reward term's value (``lylatherm_env.tasks.rewards``)",
              "reward_terms"),
    InfoEntry("cost", "the cost of the constrained formulation (``docs/constrained.md``; weights "
              "``cost_weights``)", "cost"),
    InfoEntry("cost_terms", "every cost term's value", "cost_terms"),
    _entry("saturated_fraction", "the fraction of the interval's steps in which the actuator limit cut "
           "``u``", "ingredient", ("saturation",)),
    _entry("disturbance_norm", "``|d|``, the plant disturbance at the interval's end", "ingredient",
           ("disturbance_events", "disturbance_noise")),
    _entry("plant_parameter", "the changing plant parameter (``change_field``) at the interval's end",
           "ingredient", ("plant_jumps", "plant_drift")),
    _entry("reference_amplitude", "the switching reference's amplitude factor at the interval's end",
           "ingredient", ("reference_switches",)),
    _entry("reference_frequency", "the switching reference's frequency factor at the interval's end",
           "ingredient", ("reference_switches",)),
    _entry("covered", "the extended certificate covers every active ingredient (``docs/model.md`` section 8.4)",
           "extended"),
    _entry("ultimate_error_bound", "the extended certificate's computable ultimate bound of ``|e|`` "
           "(of ``|eps| = |e - e_D|`` under the augmented anti-windup)", "extended"),
    InfoEntry("divergence", "a dict: ``step``, ``time``, ``reason``",
              _fields(step="divergence_step", time="divergence_time", reason="divergence_reason"), "diverged"),
)

#: The entries by name.
ENTRIES_BY_NAME = {e.name: e for e in ENTRIES}


def present(ingredients: Iterable[str], extended: bool) -> tuple[InfoEntry, ...]:
    """The entries a task carries on every step.

    The entries a task carries on every step, given its active ingredients and whether its
    certificate is the extended one (the ``"diverged"`` entry is added only on that step).
    """
    active = set(ingredients)
    return tuple(e for e in ENTRIES if e.when == "always" or (e.when == "extended" and extended)
                 or (e.when == "ingredient" and active.intersection(e.ingredients)))


def info_block(entries: Sequence[InfoEntry]) -> Block:
    """The dict of ``entries``, in their order, from :data:`INPUTS`."""
    return Block((), dict_display([(e.name, e.expression) for e in entries]))


def info_function(entries: Sequence[InfoEntry]) -> Compiled:
    """The function of :data:`INPUTS` that returns the dict of ``entries``, in their order."""
    return info_block(entries).function("info", INPUTS)


def info_table(width: int = 100) -> str:
    """The Markdown list of the entries.

    The Markdown list of :data:`ENTRIES`, each line at most ``width`` characters (the env's
    docstring holds it).
    """
    import textwrap

    def when(entry: InfoEntry) -> str:
        if entry.when == "ingredient":
            return "with " + " or ".join(f"``{i}``" for i in entry.ingredients)
        return {"always": "every step", "extended": 'under ``certificate_scope="extended"``',
                "diverged": "only the step the loop diverged"}[entry.when]

    lines: list[str] = []
    for e in ENTRIES:
        lines += textwrap.wrap(f"- ``{e.name}`` ({when(e)}): {e.meaning}.", width, subsequent_indent="  ",
                               break_on_hyphens=False, break_long_words=False)
    return "\n".join(lines)


__all__ = ["ENTRIES", "ENTRIES_BY_NAME", "INPUTS", "InfoEntry", "info_block", "info_function", "info_table", "present"]
