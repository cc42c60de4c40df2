"""Writes the docs site's task pages, one per registered task, the way Gymnasium's env pages
read (spaces, reward, starting state, episode end, arguments, version history), from the one
place each fact lives: the environment classes' docstrings, the task registry and the spaces
of an environment built from the ID.

    python3 scripts/tools/generate_docs.py           # write docs/tasks/*.md
    python3 scripts/tools/generate_docs.py --check   # exit 1 if a page is out of date (CI)

Run it from outside the repository root, so that the installed package (with its compiled
core) is imported.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import gymnasium as gym

import lylatherm_env  # noqa: F401  (registers the tasks)
from lylatherm_env.envs.family import SINGLE_ENVS
from lylatherm_env.envs.lylatherm import LyLAThermEnv
from lylatherm_env.statistics import format_summary, summarize
from lylatherm_env.tasks.registry import FAMILY, PAPER, TASKS, TaskSpec

ROOT = Path(__file__).resolve().parents[2]
PAGES = ROOT / "docs" / "tasks"
#: The committed open-loop study, as the package ships it (each task page's baseline table).
REFERENCE = ROOT / "lylatherm_env" / "learning" / "reference_baselines.json"
BASELINE_NAMES = {"constant": "best constant kT", "two_level": "two-level step", "cma": "CMA-ES schedule",
                  "decay": "refined decay"}
ROW_NAMES = {"ppo": "PPO", "ppo-gain": "PPO (gain)", "sac": "SAC", "sac-gain": "SAC (gain)"}
STUDY = "python scripts/studies/open_loop_baselines.py"
ROLE = re.compile(r":(?:class|func|meth|mod|data|attr|exc|obj):`(~?)([^`]+)`")
#: Sections of LyLAThermEnv's docstring that every task shares, in Gymnasium's order.
SHARED = ("Action Space", "Observation Space", "Starting State", "Episode End")

#: Sections written from each task's own settings (an environment built from its ID), not
#: copied from LyLAThermEnv's docstring: a family task's horizon and initial state are its own.
FROM_SETTINGS = ("Starting State", "Episode End")


def vector(values: list[float]) -> str:
    return "[" + ", ".join(f"{v:g}" for v in values) + "]"


def starting_state(base: LyLAThermEnv) -> str:
    """What a reset starts from, read off the task's configuration."""
    config = base.config
    x0 = vector(list(config["x0"]))
    spread = config["x0_spread"]
    state = (f"`x(0)` drawn uniformly, each coordinate within +-{spread:g} of `x0 = {x0}`, at every reset"
             if spread > 0 else f"`x(0) = x0 = {x0}`")
    low, high = config["weight_scale_range"]
    scale = (f", multiplied by a factor drawn log-uniformly in [{low:g}, {high:g}] at every reset"
             if (low, high) != (1.0, 1.0) else "")
    return (f"{state}; Kaiming-normal initial weights{scale}. Both are drawn from a seed that `reset` takes "
            "from `self.np_random` (so `reset(seed=s)` fixes the episode); `options[\"initial_weights\"]` "
            "and `options[\"x0\"]` give them instead.")


def episode_end(base: LyLAThermEnv) -> str:
    """How an episode ends, read off the task's configuration."""
    config = base.config
    return (f"- Termination: the closed loop diverged (`x` or `theta` not finite, or `|x| > state_bound` "
            f"= {config['state_bound']:g}); `info[\"divergence\"]` says when and why.\n"
            f"- Truncation: `t` reached `t_f` ({config['t_f']:g} s, {base.task.horizon} steps; "
            "`env.spec.max_episode_steps`).")


def markdown(text: str) -> str:
    """A docstring's text as Markdown: roles become code spans, ``docs/model.md`` a link
    (Python-Markdown's tables already keep a ``|`` inside a code span in its cell).
    """
    text = ROLE.sub(lambda m: f"`{m.group(2).rsplit('.', 1)[-1] if m.group(1) else m.group(2)}`", text)
    text = re.sub(r"``([^`]+)``", r"`\1`", text)
    return text.replace("`docs/model.md`", "[the model](../model.md)")


def sections(doc: str) -> dict[str, str]:
    """A Gymnasium-style docstring's ``## Heading`` sections, by heading (dedented)."""
    lines = doc.expandtabs().splitlines()
    indent = min((len(line) - len(line.lstrip()) for line in lines[1:] if line.strip()), default=0)
    text = "\n".join([lines[0], *(line[indent:] for line in lines[1:])])
    found: dict[str, str] = {}
    for chunk in re.split(r"^## ", text, flags=re.M)[1:]:
        heading, _, body = chunk.partition("\n")
        found[heading.strip()] = body.strip()
    return found


def summary_table(spec: TaskSpec) -> str:
    """The header table of a task page, from an environment built from the ID."""
    env = gym.make(spec.id)
    try:
        base = env.unwrapped
        assert isinstance(base, LyLAThermEnv)
        steps = round(base.config["t_f"] / base.task.control_interval)
        rows = [
            ("Action Space", f"`{env.action_space}`"),
            ("Observation Space", f"`Box(low, high, {env.observation_space.shape}, float32)`"),
            ("Episode", f"{base.config['t_f']:g} s: {steps} steps of {base.task.control_interval:g} s "
                        f"({base.task.inner_steps} inner steps each)"),
            ("Plant", f"`{base.config['plant']}`, n = {base.config.dimension}, "
                      f"p = {base.config.parameter_count} network parameters"),
            ("kT range", f"[0, {base.k_t_max:.4g}]"),
            ("Single env", f'`gymnasium.make("{spec.id}")`'),
            ("Native batch", f'`gymnasium.make_vec("{spec.id}", num_envs=N)`'),
            ("Anywhere the package is importable", f'`gymnasium.make("lylatherm_env:{spec.id}")`'),
        ]
    finally:
        env.close()
    return "\n".join(["| | |", "|---|---|", *(f"| {k} | {v} |" for k, v in rows)])


def baselines(task_id: str) -> str:
    """A task's section "Baselines": the committed open-loop study's table, with its commands."""
    entry = json.loads(REFERENCE.read_text())["tasks"].get(task_id)
    commands = ["```bash", f"lylatherm tasks --task {task_id}    # every baseline of the task, held out",
                f"{STUDY} --task {task_id}    # tunes and scores these four again",
                "```"]
    if entry is None:
        return "\n".join([
            "The open-loop baselines of this task are not in the committed study yet: `lylatherm tasks` tunes "
            "them on the tuning seeds (the two-level step, the CMA-ES schedule and the refined decay, with the "
            "search budgets of `lylatherm_env.settings.OPEN_LOOP_PLAN`; a quarter of an hour to an hour on two "
            "cores) and caches them; the study adds them to the table.", "", *commands])
    tuning, held = entry["tuning_seeds"], entry["held_out_seeds"]
    lines = [f"The non-learned baselines of the [open-loop study](../results.md#does-feedback-matter-the-committed-"
             f"runs-against-open-loop-schedules), tuned on the tuning seeds {tuning[0]}-{tuning[-1]} only and scored "
             f"on the held-out seeds {held[0]}-{held[-1]} (mean return [95% t-interval]); * the strongest, the best "
             "tuning mean (chosen on the tuning seeds). Shipped in `lylatherm_env/learning/reference_baselines.json`, "
             "which `lylatherm tasks`, `evaluate`, `verdict` and `score` read.", "",
             "| baseline | chosen on the tuning seeds | search budget (schedules) | tuning mean | held-out return |",
             "|---|---|---|---|---|"]
    for key, name in BASELINE_NAMES.items():
        b, t = entry["baselines"][key], entry["tunings"][key]
        mark = "* " if key == entry["strongest"] else ""
        lines.append(f"| {mark}{name} | {b['name']} | {t['evaluations']} x {len(tuning)} seeds | "
                     f"{b['tuning_mean']:.4f} | {format_summary(summarize(b['returns']).as_dict())} |")
    rows = [f"| {ROW_NAMES.get(label, label)} ({len(row['runs'])} committed runs, mean over them) | "
            f"{format_summary(summarize([sum(v) / len(v) for v in zip(*row['returns'])]).as_dict())} |"
            for label, row in entry["rows"].items()]
    if rows:
        lines += ["", "| learned row | held-out return |", "|---|---|", *rows]
    else:
        lines += ["", "No committed learned runs of this task are in the study."]
    return "\n".join([*lines, "", *commands])


def page(spec: TaskSpec) -> str:
    """The Markdown page of one task."""
    env = gym.make(spec.id)
    try:
        base = env.unwrapped
        assert isinstance(base, LyLAThermEnv)
        settings = {"Starting State": starting_state(base), "Episode End": episode_end(base)}
    finally:
        env.close()
    shared = {**sections(LyLAThermEnv.__doc__ or ""), **settings}
    own = shared if spec is PAPER else sections(SINGLE_ENVS[spec.id].__doc__ or "")
    parts = [f"# {spec.id}", "", spec.summary, "", summary_table(spec), ""]
    order = ["Description", *SHARED[:2], "Rewards", *SHARED[2:], "Arguments", "Version History"]
    for heading in order:
        body = own.get(heading) if heading in ("Description", "Rewards", "Arguments", "Version History") \
            else shared[heading]
        if body is None:
            continue
        if spec is not PAPER and heading in SHARED and heading not in FROM_SETTINGS:
            body = f"As in [LyLATherm-v0](LyLATherm-v0.md#{heading.lower().replace(' ', '-')}):\n\n{body}"
        parts += [f"## {heading}", "", markdown(body), ""]
    parts += ["## Baselines", "", baselines(spec.id), ""]
    if spec is PAPER:
        parts += ["## Vectorized environment", "", markdown(shared["Vectorized environment"]), ""]
    parts.insert(0, "<!-- Generated by scripts/tools/generate_docs.py from the docstrings and the task registry. -->")
    return "\n".join(parts).rstrip() + "\n"


def index() -> str:
    """The tasks' overview page."""
    rows = [f"| [{s.id}]({s.id}.md) | {s.summary} | {markdown('``' + s.reward + '``')} |" for s in (PAPER, *FAMILY)]
    return "\n".join([
        "<!-- Generated by scripts/tools/generate_docs.py from the docstrings and the task registry. -->",
        "# Tasks", "",
        "Every task is a registered Gymnasium ID with a single env and a native batch "
        "(`gymnasium.make_vec`), stepped in Rust. `LyLATherm-v0` is the paper's task; in it `kT` only adds "
        "feedback gain, so the largest admissible constant is the best policy. The family puts the loop "
        "where gain costs something. A task's arguments are defaults: any argument given to "
        "`gymnasium.make` overrides them.", "",
        "| task | what it is | reward |", "|---|---|---|", *rows, "",
        "Where the best constant `kT` lies in each task, and what a tuned schedule buys over it, is in "
        "[RL results](../results.md).", "",
    ])


def pages() -> dict[Path, str]:
    """Every generated page, by path."""
    assert set(TASKS) == {PAPER.id, *(s.id for s in FAMILY)}
    out = {PAGES / f"{spec.id}.md": page(spec) for spec in (PAPER, *FAMILY)}
    out[PAGES / "index.md"] = index()
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only check that the pages are up to date")
    args = parser.parse_args()
    stale = []
    for path, text in pages().items():
        if path.exists() and path.read_text() == text:
            continue
        if args.check:
            stale.append(path)
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
            print(f"wrote {path.relative_to(ROOT)}")
    if stale:
        print("out of date (run python3 scripts/tools/generate_docs.py): " + ", ".join(str(p) for p in stale),
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
