"""The registered tasks: ``LyLATherm-v0`` and its family.

The registered tasks: ``LyLATherm-v0`` (the paper's task) and a family in which the world makes
the temperature decision matter.

Each :class:`TaskSpec` names its scenario ingredients and its reward, and gives the keyword
arguments it adds to ``LyLATherm-v0``; a user's own arguments override them. In the paper's task
``kT`` only adds feedback gain, so the largest admissible constant is the best policy; in the
family, sensor noise, disturbances, actuator limits and a changing plant make gain costly, and
the best constant ``kT`` lies inside the range (``lylatherm tasks`` measures where).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from lylatherm_env.tasks.noise_levels import FIELD, LEVELS


@dataclass(frozen=True)
class TaskSpec:
    """A registered task: its ID, what it is, its ingredients and reward, and its arguments."""

    id: str
    summary: str
    ingredients: str
    reward: str
    kwargs: dict[str, Any] = field(default_factory=dict)
    #: What each version changed, newest first (Gymnasium's "Version History").
    versions: tuple[str, ...] = ("v0: first release.",)

    @property
    def version(self) -> int:
        """The task's version number (``LyLATherm-Disturbed-v1`` -> 1)."""
        return int(self.id.rsplit("-v", 1)[1])

    @property
    def class_name(self) -> str:
        """The name of its environment class.

        The name of its environment class (``LyLATherm-Noisy-v0`` -> ``LyLAThermNoisyEnv``,
        ``LyLATherm-Disturbed-v1`` -> ``LyLAThermDisturbedV1Env``).
        """
        name, version = self.id.rsplit("-v", 1)
        middle = name.removeprefix("LyLATherm").replace("-", "")
        return f"LyLATherm{middle}{'' if version == '0' else 'V' + version}Env"

    @property
    def extended_certificate(self) -> bool:
        """Whether the shield uses the certificate extended to the task's ingredients."""
        return self.kwargs.get("certificate_scope") == "extended"


#: The paper's task (arguments as given).
PAPER = TaskSpec(
    "LyLATherm-v0",
    "The paper's task: its plant, trajectory and initial condition, 30 s episodes.",
    "none: the paper's closed loop",
    "-(tracking_rms + 0.01 approximation_rms + 100 divergence)",
)

#: The sensor-noise level drawn per episode by the task's own code (kept for the committed runs).
NOISE_LEVEL_V0 = TaskSpec(
    "LyLATherm-NoiseLevel-v0",
    "The sensor-noise level drawn per episode: the kT that pays depends on a level the agent "
    "can only infer from the noise in what it observes.",
    "those of LyLATherm-Noisy-v0, with each episode's sensor_noise_std drawn uniformly from seven "
    "log-spaced levels, 0.001 to 0.03 (lylatherm_env.tasks.noise_levels; its own generator, seeded "
    "from the reset seed; the level drawn is in the reset info's \"instance\")",
    "-(tracking_rms + 100 divergence), tracking_rms the RMS of the true |e| over the interval",
    {"sensor_noise_std": LEVELS[3], "noise_levels": LEVELS, "x0_spread": 0.5,
     "weight_scale_range": (0.5, 1.5), "t_f": 10.0, "reward_weights": {"tracking_rms": 1.0}},
    versions=("v0: first release; kept, bit for bit, for its committed runs (runs/feedback): use "
              "LyLATherm-NoiseLevel-v1, the same levels as an instance set, for new work.",),
)

#: The same task as an instance set: the seven levels, a random selector on the instance stream.
NOISE_LEVEL_V1 = TaskSpec(
    "LyLATherm-NoiseLevel-v1",
    "The sensor-noise level drawn per episode, as an instance set: the kT that pays depends on a "
    "level the agent can only infer from the noise in what it observes.",
    "those of LyLATherm-Noisy-v0, with each episode's sensor_noise_std one of seven log-spaced "
    "levels, 0.001 to 0.03: the instance set instances=[{\"sensor_noise_std\": level}, ...] with "
    "instance_selector=\"random\" (uniform, from the env's instance stream; "
    "lylatherm_env.envs.instance_selection), the index of the level drawn in the reset info's "
    "\"instance\"; use_test_set() and use_training_set() move it to the registered splits "
    "(lylatherm_env.tasks.instance_splits)",
    NOISE_LEVEL_V0.reward,
    {"sensor_noise_std": LEVELS[3], "x0_spread": 0.5, "weight_scale_range": (0.5, 1.5), "t_f": 10.0,
     "reward_weights": {"tracking_rms": 1.0}, "instances": tuple({FIELD: level} for level in LEVELS),
     "instance_selector": "random"},
    versions=("v1: the same levels drawn by the instance machinery (issue 48) instead of the "
              "task's own code: info[\"instance\"] is the level's index in the set, as for every "
              "instance set, the draw runs on the instance stream (so v1 draws other levels than v0 "
              "for the same seed), and the registered train and test splits apply. Use v1 for new "
              "work; v0 is kept, bit for bit, for its committed runs.",
              "v0: first release (the task's own draw, lylatherm_env.tasks.noise_levels; "
              "info[\"instance\"] a dict of the level)."),
)


#: The disturbed task, v0; v1 adds the remedies of docs/model.md section 8 to its arguments.
DISTURBED_V0 = TaskSpec(
    "LyLATherm-Disturbed-v0",
    "Disturbance pulses under sensor noise and an actuator limit: gain is worth most while a "
    "pulse lasts.",
    "pulses d ~ U(-30, 30)^5 added to the plant at 0.5 per second (Poisson), 0.3 s each; sensor "
    "noise 0.01; |u_i| <= 100; x(0) within +-0.5 of the paper's; 10 s episodes",
    "-(tracking_rms + 100 divergence)",
    {"sensor_noise_std": 0.01, "disturbance_rate": 0.5, "disturbance_amplitude": 30.0,
     "disturbance_duration": 0.3, "u_max": 100.0, "x0_spread": 0.5, "t_f": 10.0,
     "reward_weights": {"tracking_rms": 1.0}},
)

#: The disturbed task with the remedies of docs/model.md section 8 (v2 adds the frozen gradient).
DISTURBED_V1 = TaskSpec(
    "LyLATherm-Disturbed-v1",
    "Disturbance pulses under sensor noise and an actuator limit, with the augmented-error "
    "anti-windup and the shield on the extended certificate (which covers saturation only under "
    "an assumed deficit_bound, so it reports every action inadmissible): the approximation is "
    "back in the reward.",
    "those of LyLATherm-Disturbed-v0, with anti_windup = \"augmented\" (docs/model.md, section "
    "8.1) and certificate_scope = \"extended\" (section 8.4)",
    "-(tracking_rms + 0.01 approximation_rms + 100 divergence)",
    {**DISTURBED_V0.kwargs, "anti_windup": "augmented", "certificate_scope": "extended",
     "reward_weights": {"tracking_rms": 1.0, "approximation_rms": 0.01}},
    versions=("v1: the augmented-error anti-windup on, the shield on the certificate extended to "
              "sensor noise, disturbance events and saturation, and the approximation term "
              "(0.01 approximation_rms) back in the reward, which v0 left out because its "
              "saturated loop blew the approximation up.",
              "v0: first release."),
)

#: The family, next to the paper's task.
FAMILY: tuple[TaskSpec, ...] = (
    TaskSpec(
        "LyLATherm-Noisy-v0",
        "Sensor noise: every unit of feedback gain also feeds the measurement noise back.",
        "sensor noise of standard deviation 0.01 on every coordinate (the controller and the agent "
        "see x + n); x(0) drawn within +-0.5 of the paper's per coordinate; the initial weights "
        "scaled by a factor drawn log-uniformly in [0.5, 1.5]; 10 s episodes",
        "-(tracking_rms + 100 divergence), tracking_rms the RMS of the true |e| over the interval",
        {"sensor_noise_std": 0.01, "x0_spread": 0.5, "weight_scale_range": (0.5, 1.5), "t_f": 10.0,
         "reward_weights": {"tracking_rms": 1.0}},
    ),
    DISTURBED_V0,
    DISTURBED_V1,
    TaskSpec(
        "LyLATherm-Disturbed-v2",
        "Disturbance pulses under sensor noise and an actuator limit, with the augmented-error "
        "anti-windup and the gradient frozen while saturated: no kT of the range winds the weights "
        "up.",
        "those of LyLATherm-Disturbed-v1, with anti_windup = \"augmented-freeze\" (the augmented "
        "error, and no gradient term in a saturated step; docs/model.md, section 8.1)",
        DISTURBED_V1.reward,
        {**DISTURBED_V1.kwargs, "anti_windup": "augmented-freeze"},
        versions=("v2: anti_windup = \"augmented-freeze\": v1's augmented error alone let the "
                  "approximation blow up at the low end of the kT range (9, 6 and 1 of 200 "
                  "episodes at kT = 0, 0.03 and 0.1; docs/results.md), the frozen gradient in no "
                  "episode. (The freeze is not covered by the certificate: its cross-term bound leaves the "
                  "state bound; docs/model.md, section 8.)",
                  *DISTURBED_V1.versions),
    ),
    TaskSpec(
        "LyLATherm-Changing-v0",
        "A changing plant and a switching reference under light sensor noise.",
        "the paper plant's coefficient a1 jumps to U(0, 10) at 0.3 per second; the reference's "
        "amplitude switches to U(0.5, 1.5) and its frequency to U(0.5, 2) at 0.2 per second (phase "
        "continuous); sensor noise 0.005; 10 s episodes",
        "-(tracking_rms + 100 divergence)",
        {"sensor_noise_std": 0.005, "change_field": "paper_a1", "change_rate": 0.3,
         "change_range": (0.0, 10.0), "reference_switch_rate": 0.2,
         "reference_amplitude_range": (0.5, 1.5), "reference_frequency_range": (0.5, 2.0),
         "t_f": 10.0, "reward_weights": {"tracking_rms": 1.0}},
    ),
    NOISE_LEVEL_V0,
    NOISE_LEVEL_V1,
    TaskSpec(
        "LyLATherm-Lorenz-v0",
        "The Lorenz system tracking a periodic orbit at the attractor's height.",
        "the Lorenz plant (sigma = 10, rho = 28, beta = 8/3) instead of the paper's; 10 s episodes",
        "-(tracking_rms + 0.01 approximation_rms + 100 divergence)",
        {"plant": "lorenz", "t_f": 10.0},
    ),
    TaskSpec(
        "LyLATherm-Ring-v0",
        "A ring of five coupled Van der Pol oscillators (n = 10) tracking a travelling wave: the "
        "plant of any dimension (give plant=\"vdp-ring-<n>\" for n = 4, 6, 20 or 50).",
        "the Van der Pol ring (mu = 1, kappa = 1) instead of the paper's plant, its reference "
        "q_d,i = 2 sin(t + 2 pi (i - 1) / 5); 10 s episodes",
        "-(tracking_rms + 0.01 approximation_rms + 100 divergence)",
        {"plant": "vdp-ring-10", "t_f": 10.0},
    ),
)

#: Every registered task by ID.
TASKS: dict[str, TaskSpec] = {spec.id: spec for spec in (PAPER, *FAMILY)}


def task_kwargs(spec: TaskSpec, user: dict[str, Any]) -> dict[str, Any]:
    """The task's arguments with the user's on top.

    The task's arguments with the user's on top. A configuration field the user gives in
    ``overrides`` also takes precedence over the task's own value of it.
    """
    defaults = dict(spec.kwargs)
    for key in user.get("overrides") or {}:
        defaults.pop(key, None)
    return {**defaults, **user}
