"""One run's step in one compiled function: the fast path of ``LyLAThermEnv.step``.

After an interval, a step turns the engine's report into the observation, the reward and its
terms, the cost and its terms, and ``info``: four declared parts
(:mod:`~lylatherm_env.tasks.observations`, :mod:`~lylatherm_env.tasks.rewards`,
:mod:`~lylatherm_env.tasks.costs`, :mod:`~lylatherm_env.tasks.info_entries`), each compiled
from its entries' expressions (:mod:`~lylatherm_env.tasks.compiled`). :func:`one_run_step`
joins the four into one function that reads each report field once, instead of once per part
that names it.

It serves the intervals in which neither divergence nor a blown-up approximation bounds the
reward, which is nearly all of them. The task's general path (``Task.outcome`` and
``Task.observe_report``) serves the others and every batch, from the same blocks, and
``tests/test_tasks.py`` checks that both give the same bits.
"""

from __future__ import annotations

from collections.abc import Sequence

from lylatherm_env.tasks import info_entries
from lylatherm_env.tasks.compiled import Block, Compiled, compile_function, merged, read_report_once


def one_run_step(reward: Block, cost: Block, observation: Block,
                 entries: Sequence[info_entries.InfoEntry]) -> Compiled:
    """One run's interval report as ``(observation, reward, terminated, truncated, info)``.

    For an interval that neither diverged nor blew the approximation up; the compiled function
    takes ``report`` and ``law_limit`` (``Cost.law_limit``, the largest admissible ``kT`` of a law).

    Args:
        reward: The reward's block (``Reward.block``).
        cost: The cost's block (``Cost.block``).
        observation: The observation's block for one run (``ObservationLayout.one_run_block``).
        entries: The ``info`` entries (``Task.info_entries``).

    Returns:
        The compiled function, with its source.
    """
    info = info_entries.info_block(entries)
    lines = ["blown_up = False",
             *reward.lines,
             "limit = law_limit((report.c0, report.cx, report.ctheta, report.ce))",
             *cost.lines,
             *observation.lines,
             f"info = {info.result}",
             "finished = report.finished"]
    return compile_function("one_run_step", ["report", "law_limit"],
                            [*read_report_once(lines), "return observation, -reward_total, False, finished, info"],
                            merged(reward.namespace, cost.namespace, observation.namespace, info.namespace))


__all__ = ["one_run_step"]
