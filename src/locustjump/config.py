"""Validated run configuration: dataclasses, TOML, named presets, dotted overrides.

One source of truth for every tunable number. Defaults are the paper's
protocol; presets are overrides on top of them, merged into fresh copies.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
import types
import typing
from dataclasses import dataclass, field

FITNESS_KINDS = ("paper", "robust")
TASK_FITNESS_KINDS = ("approach", "robust")  # the goal-directed stages' (fitness.py)
BACKENDS = ("batch", "reference", "ray", "warp")
ENGINES = ("mujoco", "warp")  # what a replay can run on: C MuJoCo (any backend but warp) or MuJoCo Warp
OPTIMIZERS = ("rcga", "cmaes")
CMA_RESTARTS = ("none", "restart", "ipop")  # optimizer.restarts
SELECTING_STAGES = ("takeoff", "compose")  # the stages with a final choice in held-out worlds (select_worlds)
SELECT_BARS = ("robustness", "seed")  # what a held-out world asks of a candidate (select_bar)
STEERING = ("none", "split")  # controller.steering
MIRROR_TURNS = ("none", "flip", "average")  # controller.mirror_turns
INTEGRATORS = ("implicitfast", "RK4", "implicit", "Euler")
MAX_WORLD_OFFSET = 0.1  # rad: worlds are small perturbations of the crouch, not other postures
# Sizes past which a run would exhaust memory or never end: an error, not an attempt
MAX_POPULATION = 100_000
MAX_HIDDEN = 10_000
MAX_STEPS = 1_000_000  # control steps of one trial (2.3 h of simulated time)
MAX_SUBSTEPS = 1024  # physics steps per control step: 1/122880 s
MODEL_INTEGRATOR = "model"  # physics.integrator: keep the model file's own <option integrator>
MODEL_CONDIM = 0  # physics.foot_condim: keep the model file's own condim
FOOT_CONDIMS = (MODEL_CONDIM, 1, 3, 4, 6)  # MuJoCo's contact dimensionalities
MODEL_TIMECONST = 0.0  # physics.contact_timeconst: keep the model file's own solref
STAGES = ("takeoff", "landing", "compose")  # the paper's pipeline, which reproduce runs
TASK_STAGES = ("goal", "light", "follow")  # goal-directed stages on the steerable skills (issue 16)
TURNING_STAGES = STAGES  # the stages that may train on turn commands (Config.stage_commands)
TURN_OF = ("flight", "body", "both", "pivot")  # what a turning take-off's aim is held against (takeoff.turn_of)
CYCLE_COMMANDS = ("held", "alternate")  # takeoff.cycle_commands
BODY_HEADING_AT = ("touchdown", "end")  # where a turning take-off's body heading is read (takeoff.body_heading_at)
ALL_STAGES = STAGES + TASK_STAGES  # appended: a stage's index seeds its generator, so old runs keep theirs
CONTROL_DT = 1.0 / 120.0  # the paper's control step, s
PRETRAINED_FILE = "pretrained.npz"  # package data: the paper's pipeline, as shipped
STEERING_FILE = "pretrained_steering.npz"  # package data: the steerable locust's skills and seeking controllers
LONGEST_FILE = "pretrained_longest.npz"  # package data: the longest converged take-off found, and its pipeline
# --pretrained NAME: the file, and the stage of it
PRETRAINED_NAMES = {
    "takeoff": (PRETRAINED_FILE, "takeoff"),
    "landing": (PRETRAINED_FILE, "landing"),
    "compose": (PRETRAINED_FILE, "compose"),
    "longest-takeoff": (LONGEST_FILE, "takeoff"),
    "longest-landing": (LONGEST_FILE, "landing"),
    "longest-compose": (LONGEST_FILE, "compose"),
    "turn": (STEERING_FILE, "takeoff"),
    "goal": (STEERING_FILE, "goal"),
    "light": (STEERING_FILE, "light"),
    "follow": (STEERING_FILE, "follow"),
}


def substeps_for(timestep: float, control_dt: float = CONTROL_DT) -> int:
    """Physics steps per control step; raises if timestep does not divide control_dt."""
    if not timestep > 0:
        raise ValueError(f"physics.timestep must be positive, got {timestep}")
    n = round(control_dt / timestep)
    if n < 1 or abs(n * timestep - control_dt) > 1e-12 * max(1.0, control_dt):
        raise ValueError(
            f"physics.timestep={timestep!r} does not divide the control step 1/120 s "
            f"(use 1/(120*k), e.g. {control_dt / max(n, 1)!r})"
        )
    return n


class ConfigError(ValueError):
    """A config value, key or file is wrong; the message names it."""


@dataclass(frozen=True)
class PhysicsConfig:
    timestep: float = 1.0 / 960.0
    """Physics step in seconds; must divide the 1/120 s control step."""
    integrator: str = "RK4"
    """MuJoCo's integrator (implicitfast, RK4, implicit, Euler), set here over the
    model file's; "model" keeps the model file's own. RK4 at 1/960 s because implicitfast at 1/480 s leaves the stiff
    servos under-resolved and evolution exploits the error (docs/model.md,
    "Convergence under evolution")."""
    model_file: str = ""
    """An MJCF file to use instead of the packaged locust (same joint, actuator and sensor names)."""
    foot_condim: int = MODEL_CONDIM
    """The feet's contact dimensionality, set here over the model file's: 3 (sliding
    friction), 4 (and torsional: a planted foot resists spinning about the normal), 6
    (and rolling); 0 keeps the model file's own (3 in the packaged locust). A steering
    take-off's turn converges with 4 (docs/model.md, "Torsional friction at the feet")."""
    contact_timeconst: float = MODEL_TIMECONST
    """s: the time constant of every contact (solref's first value, on every geom),
    set here over the model file's; 0 keeps the file's own (0.02 s in the packaged
    locust, MuJoCo's default, under which the feet sink millimetres into the floor:
    docs/model.md, "How deep the contacts go"). At least twice the timestep, below
    which MuJoCo would raise it to that silently, and so differently at each step."""


@dataclass(frozen=True)
class ControllerConfig:
    hidden: int = 15
    """Hidden units of every ANN (the paper's 15)."""
    max_delta_deg: tuple[float, ...] = (2.0, 2.0, 2.0, 10.0, 10.0)
    """Largest angle change per control step, degrees: theta1..3, phi1..2."""
    weight_bound: float = 5.0
    """Genes of weights and biases are kept inside [-weight_bound, weight_bound]."""
    init_bound: float = 1.0
    """Generation 0 draws weights uniformly from [-init_bound, init_bound]."""
    temperature_bounds: tuple[float, float] = (0.2, 5.0)
    """Range of the evolved sigmoid temperature."""
    mirror_turns: str = "none"
    """The steerable locust's left-right symmetry (docs/model.md). none: the ANN as it
    is; flip: at a negative turn command the ANN acts as the mirror image of itself at
    the positive one, so a skill that veers left on +u veers right on -u; average:
    every action is the mean of the ANN's and of its mirror image's, so that mirrored
    states and commands get mirrored actions everywhere, and command 0 from a
    symmetric posture jumps straight."""
    steering: str = "none"
    """none: the paper's locust, left and right driven together, so it cannot turn;
    split: the steerable locust, each hind joint driven per side (7 outputs, each at
    its joint's rate limit) and 3 more inputs (the hind joints' left-right asymmetry
    and a turn command); docs/model.md."""
    restore_steps: int = 0
    """Composed gaits (compose and the goal-directed stages): when the upper ANN hands
    over from the landing to the take-off, every servo target first moves back toward
    the crouch for this many control steps, at its rate limit, from the joint's measured
    angle (a scripted stand-up, no ANN; controllers.Restore), and the take-off ANN takes
    over after it. The landings evolved here leave phi1 at its limit, a posture no
    take-off was trained from. 0: the paper's, straight to the take-off ANN."""


@dataclass(frozen=True)
class GAConfig:
    population: int = 50
    generations: int = 1000
    """Generations per stage, unless a stage sets its own."""
    elite_frac: float = 0.10
    crossover_frac: float = 0.30
    blx_frac: float = 0.30
    mutation_rate: float = 0.001
    """Per-gene mutation probability for every non-elite."""
    blx_alpha: float = 0.5
    tournament_size: int = 3
    mutation_sigma: float = 0.1
    """Gaussian mutation step, as a fraction of the gene's range."""
    restart_stagnation: int = 0
    """Restart (every non-elite drawn afresh from the initial range) when the best has
    not improved for this many generations; 0: never (the paper's GA)."""
    restart_diversity: float = 0.0
    """Restart when the population's diversity (mean per-gene std over range) falls
    below this; 0: never."""


@dataclass(frozen=True)
class OptimizerConfig:
    kind: str = "rcga"
    """rcga (the paper's GA, settings in [ga]) or cmaes (pycma's CMA-ES). Both take
    ga.population and the generations, and evaluate within the same bounds."""
    sigma0: float = 0.5
    """CMA-ES: initial step size, in units of each gene's initial half-range."""
    restarts: str = "none"
    """CMA-ES: none; restart (a fresh CMA-ES from a new mean when pycma's termination
    criteria fire, or after ga.restart_stagnation generations without a new best);
    ipop (the same, doubling the population at each restart). The RCGA's restarts
    are ga.restart_stagnation and ga.restart_diversity."""
    rescore_best: bool = False
    """Where every generation scores in worlds or on targets of its own ([randomize],
    the goal-directed stages): score the best so far again in them each generation (one
    more evaluation), and replace it only by a genome that beats it there. Otherwise
    the best ever is largely the generation whose draws were easiest. No effect where
    every generation scores the same worlds."""


@dataclass(frozen=True)
class TakeoffConfig:
    steps: int = 100
    fitness: str = "paper"
    upright_margin: float = 0.25
    """Robust fitness: the jump earns full credit only if S_y stays this far above
    its bar of 0.5 all trial long, and proportionally less nearer it (0: a step)."""
    height_exponent: float = 1.0
    """Robust fitness: the first jump pays D * H**height_exponent. At one launch speed,
    1 (the paper's product) is best at a 60-degree launch, 0.5 at 55 and 0 (distance
    alone) at 45, which goes 15% further than 60 (fitness.takeoff_robust)."""
    cycles: int = 1
    """Robust fitness: take-offs per trial. After each take-off of `steps`, the
    stand-up (controller.restore_steps) and this take-off ANN run again, as in a
    composed gait's string of jumps, so that a skill is fitted to the posture it
    leaves as well as to the crouch; the fitness is the mean of each take-off's own,
    and nothing from the first overturn on (fitness.takeoff_cycles). 1: the paper's
    one jump."""
    cycle_commands: str = "held"
    """takeoff.cycles above 1, a steering take-off (CYCLE_COMMANDS): held, every cycle
    at the trial's command; alternate, the trial's command in the first, third, ...
    cycles and command 0 in the others, so that a pivot starts from where a straight
    jump left the locust and the other way round."""
    generations: int | None = None
    optimizer: str = ""
    """This stage's optimiser (rcga or cmaes); empty: optimizer.kind."""
    aggregate: str = ""
    """How this stage's fitness sums up its randomised draws (as randomize.aggregate);
    empty: randomize.aggregate."""
    sampling: str = ""
    """How this stage draws its randomised worlds (as randomize.sampling); empty:
    randomize.sampling."""
    turn_commands: tuple[float, ...] = ()
    """A steering take-off (controller.steering = "split", robust fitness): every
    genome jumps once per command u in [-1, 1], aimed u * turn_deg to the left of its
    start heading, and scores (their mean + the worst) / 2. Empty: no turning (command 0)."""
    turn_deg: float = 30.0
    """The aim of command 1, degrees to the left."""
    turn_tolerance_deg: float = 60.0
    """The heading credit falls linearly from 1 on the aim to 0 this far from it."""
    turn_of: str = "flight"
    """What the aim is held against (TURN_OF). flight: the direction the first flight
    went; body: the torso's heading when it lands, so that the next jump sets off the
    new way; both: the two credits multiplied; pivot: a turning command (u != 0) turns
    the torso on the spot, held against its heading at the trial's last step alone and
    worth takeoff.pivot_worth, however far it moves, while command 0 jumps as with both."""
    pivot_worth: float = 0.005
    """turn_of pivot: what a turning command's trial earns for a turn dead on its aim,
    upright throughout, in the robust take-off's units (turning-c4's straight 0.95 BL
    jump earns 0.0067), so that the straight jump and the pivot both count."""
    pivot_reach_m: float = 0.0
    """turn_of pivot: above 0, the pivot's credit falls linearly with the torso's net
    horizontal displacement at the last step, to 0 this far from the start, so that
    a gentle turn on the spot beats a long turning jump; 0: however far it moves."""
    body_heading_at: str = "touchdown"
    """turn_of body or both: where the torso's heading is read (BODY_HEADING_AT).
    touchdown: the first flight's first sample back on the ground; end: the trial's
    last step, so that a spin on the ground after landing counts, either way."""
    select_worlds: int = 0
    """Randomised worlds: as compose.select_worlds, a final choice among the latest
    `select_candidates` bests so far in this many held-out worlds; a take-off survives
    a world where it stays upright throughout (min S_y >= 0.5). 0: off."""
    select_candidates: int = 8
    """select_worlds: how many of the latest bests so far are replayed."""
    select_gate: bool = False
    """select_worlds: as compose.select_gate."""
    select_bar: str = "robustness"
    """select_worlds: what a held-out world asks (as compose.select_bar); seed: the
    seed bar's take-off, a first jump of 0.8 BL, upright throughout."""


@dataclass(frozen=True)
class LandingConfig:
    steps: int = 300
    """Trial length in control steps; the take-off ANN drives steps [0, takeoff.steps)."""
    fitness: str = "paper"
    rest_window: int = 30
    """Robust fitness: control steps at the end over which rest is averaged."""
    posture_weight: float = 1.0
    """Robust fitness: the weight of the joints' distance from the crouch in the rest
    cost. Every landing evolved at 1 ends with phi1 at its -20-degree limit, from where a
    steering take-off overturns (docs/results.md, issue 16); above 1 it pays more to end
    back in the crouch."""
    turn_commands: tuple[float, ...] = ()
    """The steerable locust: every genome's trial runs once per command u in [-1, 1],
    which the frozen take-off reads (its turning jumps), and scores (their mean + the
    worst) / 2, so that this stage is fitted to the take-off's turns as well. Empty:
    command 0 alone."""
    cycles: int = 1
    """Robust fitness: take-off / landing cycles per trial. After each landing of
    landing.steps, the stand-up (controller.restore_steps) and the frozen take-off run
    again, then this landing ANN, as in a composed gait's string of jumps; the fitness is
    the mean rest over every landing's last rest_window steps (fitness.landing_cycles),
    so a landing that leaves a posture the next jump tips from pays for it. 1: the
    paper's one jump."""
    generations: int | None = None
    optimizer: str = ""
    """This stage's optimiser (rcga or cmaes); empty: optimizer.kind."""
    aggregate: str = ""
    """How this stage's fitness sums up its randomised draws (as randomize.aggregate);
    empty: randomize.aggregate."""
    sampling: str = ""
    """How this stage draws its randomised worlds (as randomize.sampling); empty:
    randomize.sampling."""


@dataclass(frozen=True)
class ComposeConfig:
    steps: int = 3000
    switch_every: int = 10
    fitness: str = "paper"
    segments: int = 5
    """Robust and jumps fitness: the trial is cut into this many segments; the worst counts."""
    jump_cap_m: float = 0.15
    """Jumps fitness: m, the most one jump earns (about a body length, 0.152 m)."""
    jump_floor_m: float = 0.0
    """Jumps fitness: m, a flight shorter than this earns nothing (0.038 m is a quarter
    of the body length, a bounce in metrics.BOUNCE_BL); 0: every flight earns."""
    turn_commands: tuple[float, ...] = ()
    """The steerable locust: every genome's trial runs once per command u in [-1, 1],
    which the frozen take-off reads (its turning jumps), and scores (their mean + the
    worst) / 2, so that this stage is fitted to the take-off's turns as well. Empty:
    command 0 alone."""
    generations: int | None = None
    optimizer: str = ""
    """This stage's optimiser (rcga or cmaes); empty: optimizer.kind."""
    aggregate: str = ""
    """How this stage's fitness sums up its randomised draws (as randomize.aggregate);
    empty: randomize.aggregate."""
    sampling: str = ""
    """How this stage draws its randomised worlds (as randomize.sampling); empty:
    randomize.sampling."""
    select_worlds: int = 0
    """Randomised worlds: after the last generation, the latest `select_candidates`
    genomes that were the search's best so far are replayed in this many worlds of a
    stream training never drew (stratified over [randomize]'s ranges); the one that
    survives the most (10 jumps, never overturned; the stage's aggregate breaks a tie)
    is the stage's result. 0: off, the last best so far."""
    select_candidates: int = 8
    """select_worlds: how many of the latest bests so far are replayed."""
    select_gate: bool = False
    """select_worlds: each candidate is also replayed in the nominal world at the
    training timestep and at half and a quarter of it, and one that fails the fidelity
    gate (locustjump.fidelity) ranks below every one that passes: a gait true only at
    the training step is not chosen while another holds."""
    select_bar: str = "robustness"
    """select_worlds: what a held-out world asks of a candidate for it to count.
    robustness: the robustness bar's 10 jumps, never overturned. seed: the study's seed
    bar (locustjump.study): 20 jumps, never overturned, last three / first three >= 0.5."""


@dataclass(frozen=True)
class TaskConfig:
    """A goal-directed stage: the upper ANN reads a target on the ground (its bearing
    and distance, locustjump.tasks) and drives the frozen steerable take-off and
    landing skills: which one, and the take-off's turn command."""

    steps: int = 1500
    switch_every: int = 10
    fitness: str = "approach"
    generations: int | None = None
    optimizer: str = ""
    """This stage's optimiser (rcga or cmaes); empty: optimizer.kind."""
    aggregate: str = ""
    """How this stage's fitness sums up its randomised draws (as randomize.aggregate);
    empty: randomize.aggregate."""
    sampling: str = ""
    """How this stage draws its randomised worlds (as randomize.sampling); empty:
    randomize.sampling."""
    targets: int = 4
    """Targets each genome is scored on, drawn afresh every generation from the
    run's seed; its fitness is their mean."""
    distance: tuple[float, float] = (0.5, 2.0)
    """m: a target's start distance from the locust, drawn uniformly."""
    bearing_deg: tuple[float, float] = (-120.0, 120.0)
    """degrees from the start heading (+: left), drawn uniformly."""
    radius: float = 0.0
    """m: 0, a still target; else the light runs on a circle of this radius, starting
    on it at the drawn point and heading away from the locust."""
    speed: float = 0.0
    """m/s along that circle."""
    rest_window: int = 0
    """Control steps at the end whose progress counts as much as the whole trial's
    (the goal: reach it and stay); 0: the whole trial only."""
    eval_targets: int = 20
    """The fixed, seeded targets `evaluate --stage` replays: never drawn in training."""
    reach_bl: float = 1.0
    """Body lengths: a target within this is reached."""


@dataclass(frozen=True)
class GoalConfig(TaskConfig):
    rest_window: int = 240


@dataclass(frozen=True)
class LightConfig(TaskConfig):
    pass


@dataclass(frozen=True)
class FollowConfig(TaskConfig):
    steps: int = 3000
    distance: tuple[float, float] = (0.2, 0.4)
    radius: float = 0.5
    speed: float = 0.05


@dataclass(frozen=True)
class WorldsConfig:
    count: int = 1
    """Worlds each genome is scored in; its fitness is the worst of them. 1: the
    nominal world only (the paper's protocol)."""
    hind_start_offset: float = 1e-3
    """World k starts with both hind joints (phi1, phi2) k times this far (rad) from
    the crouch. A gait that holds only on one side of a branch point (a contact one
    control sample early or late, S_y just over a bar) loses in one of the worlds."""


@dataclass(frozen=True)
class RandomizeConfig:
    draws: int = 0
    """Worlds drawn afresh from the ranges below for every generation, from the run's
    seed; every genome runs in each, and its fitness is their `aggregate`. 0: off
    (the fixed [worlds] apply instead)."""
    aggregate: str = "mean"
    """How a genome's fitness sums up its draws: mean, min (the worst), or mean_worst
    (their half-sum)."""
    sampling: str = "uniform"
    """How a generation draws its worlds: uniform (each value independently), or
    stratified (each range cut into `draws` equal strata, one draw in each, so that
    every generation scores near both ends of every range)."""
    friction: tuple[float, float] = (1.0, 1.0)
    """Ground friction: every geom's sliding friction times a factor drawn uniformly here."""
    payload: tuple[float, float] = (0.0, 0.0)
    """Torso mass added, as a fraction of its own (its inertia scaled alike)."""
    strength: tuple[float, float] = (1.0, 1.0)
    """Actuator strength: every servo's gain and force limit times a factor drawn here
    (its damping times the square root, so the damping ratio holds)."""
    start_posture: float = 0.0
    """rad: the hind joints start a uniform draw from [0, x] away from the crouch
    (outward only: the crouch holds phi2 at its joint limit)."""
    start_pitch_deg: float = 0.0
    """degrees: the torso starts pitched by a uniform draw from [-x, x], lifted clear
    of the floor."""
    start_femur_deg: float = 0.0
    """degrees: the hind femur joints (phi1, both sides) start raised by a uniform draw
    from [0, x], with their servo targets there too: the posture a landing leaves for
    the next take-off of a composed gait (phi1 at its lower limit, -20 degrees, after
    every landing evolved here). Not a small perturbation: another start."""
    slope_deg: float = 0.0
    """degrees: the ground slopes along the jump direction by a uniform draw from
    [-x, x] (gravity tilted; positive is downhill)."""


@dataclass(frozen=True)
class EvalConfig:
    backend: str = "batch"
    nthread: int = 0
    """Physics threads for the batch backend; 0 means every core."""
    ray_address: str = ""
    device: str = ""
    """The warp backend's Warp device ("cpu", "cuda:0"); empty: a GPU where there is one."""
    control: str = "device"
    """Where the warp backend runs the observation, the ANN and the rate limit: "device",
    in Warp kernels beside the physics (backends/warp_loop.py; the steerable locust's
    policies, a composed stand-up, and starts with the femur raised, run on the host
    all the same), or "host", rollout.run_loop over copies of the state."""


CONTROLS = ("device", "host")


def engine_of(cfg: Config) -> tuple[str, ...]:
    """What computes a run's trials: ("mujoco",) for C MuJoCo in float64,
    whatever the backend and threads (bit-identical), or ("warp", eval.device, where
    the controller runs) for MuJoCo Warp in float32, whose results are its own. The
    steerable locust's controller, a composed stand-up (controller.restore_steps),
    take-offs and landings of several cycles (takeoff.cycles, landing.cycles), and any run whose worlds raise the
    femur (randomize.start_femur_deg), run on the host whatever eval.control says;
    elsewhere the two loops' controllers differ in their last bits (np.tanh against the
    C library's)."""
    ev = cfg.eval
    if ev.backend != "warp":
        return ("mujoco",)
    on_host = (
        cfg.controller.steering != "none"
        or cfg.controller.restore_steps > 0
        or cfg.landing.cycles > 1
        or cfg.takeoff.cycles > 1
        or bool(cfg.randomize.draws and cfg.randomize.start_femur_deg)
    )
    return ("warp", ev.device, "host" if on_host else ev.control)


def engine_label(cfg: Config) -> str:
    """engine_of in words: "mujoco", "warp on cpu, control on the host"."""
    engine = engine_of(cfg)
    if engine[0] != "warp":
        return "mujoco"
    return f"warp on {engine[1] or 'its preferred device'}, control on the {engine[2]}"


@dataclass(frozen=True)
class Config:
    seed: int = 0
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    ga: GAConfig = field(default_factory=GAConfig)
    optimizer: OptimizerConfig = field(default_factory=OptimizerConfig)
    takeoff: TakeoffConfig = field(default_factory=TakeoffConfig)
    landing: LandingConfig = field(default_factory=LandingConfig)
    compose: ComposeConfig = field(default_factory=ComposeConfig)
    goal: GoalConfig = field(default_factory=GoalConfig)
    light: LightConfig = field(default_factory=LightConfig)
    follow: FollowConfig = field(default_factory=FollowConfig)
    worlds: WorldsConfig = field(default_factory=WorldsConfig)
    randomize: RandomizeConfig = field(default_factory=RandomizeConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)

    def generations(self, stage: str) -> int:
        own = getattr(self, stage).generations
        return self.ga.generations if own is None else own

    def optimizer_kind(self, stage: str) -> str:
        return getattr(self, stage).optimizer or self.optimizer.kind

    def stage_commands(self, stage: str) -> tuple[float, ...]:
        """The turn commands a stage trains on (each trial once per command): the
        take-off's, landing's or compose's own turn_commands; none for the others."""
        return getattr(self, stage).turn_commands if stage in TURNING_STAGES else ()

    def stage_randomize(self, stage: str) -> RandomizeConfig:
        """[randomize] as this stage uses it: its own aggregate and sampling, where set."""
        s = getattr(self, stage)
        own = {key: getattr(s, key) for key in ("aggregate", "sampling") if getattr(s, key)}
        return dataclasses.replace(self.randomize, **own)


# Issue 14's candidate for every seed: the robust fitness in four worlds drawn afresh
# every generation (mean), the best so far scored again in each; CMA-ES with IPOP
# restarts; 150 / 30 / 15 generations: the take-off's 100 of the converged-physics
# study left seed 5 short of the bar after an IPOP restart, and 150 did not
# (docs/results.md, study-r5). The take-off ends with the one of its last 8 bests so
# far that stays upright in the most of 24 held-out worlds: study-r5's seed 4's last
# best tipped in 31% of sampled worlds and its compose failed the bar; its generation
# 93 best, the choice, tips in none.
_RANDOMIZED: dict = {
    "ga": {"generations": 150, "restart_stagnation": 20},
    "optimizer": {"kind": "cmaes", "restarts": "ipop", "rescore_best": True},
    "takeoff": {"fitness": "robust", "select_worlds": 24},
    "landing": {"fitness": "robust", "generations": 30},
    # CMA-ES composes for jumps, scored on (mean + worst) / 2 of stratified worlds: the
    # mean alone overturned, the worst alone lost what it found (seed 1, docs/results.md)
    # and the one of its last 8 bests so far that survives the most of 24 held-out worlds
    "compose": {
        "fitness": "jumps",
        "aggregate": "mean_worst",
        "sampling": "stratified",
        "generations": 15,
        "select_worlds": 24,
    },
    "randomize": {
        "draws": 4,
        "friction": [0.8, 1.25],
        "payload": [0.0, 0.1],
        "strength": [0.9, 1.1],
        "start_posture": 0.01,
        "start_pitch_deg": 1.0,
        "slope_deg": 2.0,
    },
}


PRESETS: dict[str, dict] = {
    # The paper's protocol and formulas, as written.
    "paper": {},
    # The paper's protocol with the loophole-closing fitness variants, each genome
    # scored in two worlds (the worse counts), so that knife-edge gaits do not pay.
    "robust": {
        "takeoff": {"fitness": "robust"},
        "landing": {"fitness": "robust"},
        "compose": {"fitness": "robust"},
        "worlds": {"count": 2},
    },
    "randomized": _RANDOMIZED,
    # randomized, but a compose flight shorter than a quarter body length earns nothing:
    # 2 of study-r7's 4 first seeds failed the compose's fidelity gate, one of them with a
    # gait of bounces whose jump count, and whether it overturns, changed with the
    # timestep (docs/results.md, study-r7).
    "randomized-strides": {
        **_RANDOMIZED,
        "compose": {**_RANDOMIZED["compose"], "jump_floor_m": 0.038},
    },
    # randomized, but the compose's final choice passes over a candidate that fails the
    # fidelity gate, and counts a held-out world only where it meets the seed bar (20
    # jumps, upright, last three / first three >= 0.5) rather than 10 upright jumps: of
    # study-r7's failing seeds, 4 chose a gait of bounces the gate fails while a later
    # best passes it and the whole bar (docs/results.md, study-r9).
    "randomized-gated": {
        **_RANDOMIZED,
        "compose": {**_RANDOMIZED["compose"], "select_gate": True, "select_bar": "seed"},
    },
    # A few minutes on 2 cores; the README's default main job.
    "quick": {
        "ga": {"population": 32},
        "takeoff": {"fitness": "robust", "generations": 40},
        "landing": {"fitness": "robust", "generations": 25},
        "compose": {"fitness": "robust", "generations": 8},
    },
    # Seconds; for tests and smoke checks only.
    "tiny": {
        "ga": {"population": 8, "generations": 2},
        "landing": {"steps": 160},
        "compose": {"steps": 240},
        "goal": {"steps": 240, "targets": 2, "eval_targets": 3, "rest_window": 40},
        "light": {"steps": 240, "targets": 2, "eval_targets": 3},
        "follow": {"steps": 240, "targets": 2, "eval_targets": 3},
    },
}


# ----- building, merging and validating -------------------------------------------------


def _section_types(cls) -> dict[str, typing.Any]:
    return typing.get_type_hints(cls)


def _coerce(value, hint, key: str):
    """Check a TOML value against a field's type; return it as that type."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin is typing.Union or origin is types.UnionType:
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)][0]
        return _coerce(value, inner, key)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key}: expected a list, got {type(value).__name__} {value!r}")
        n = len(args) if args and args[-1] is not Ellipsis else None
        if n is not None and len(value) != n:
            raise ConfigError(f"{key}: expected {n} values, got {len(value)}")
        elem = args[0]
        return tuple(_coerce(v, elem, f"{key}[{i}]") for i, v in enumerate(value))
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key}: expected a number, got {type(value).__name__} {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{key}: must be finite, got {value!r}")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{key}: expected an integer, got {type(value).__name__} {value!r}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key}: expected a string, got {type(value).__name__} {value!r}")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: expected true or false, got {type(value).__name__} {value!r}")
        return value
    raise ConfigError(f"{key}: unsupported type {hint}")


def from_dict(data: dict) -> Config:
    """Build and validate a Config from nested plain data (as TOML gives)."""
    if not isinstance(data, dict):
        raise ConfigError("config: expected a table")
    top = _section_types(Config)
    kwargs = {}
    for key, value in data.items():
        if key not in top:
            raise ConfigError(f"unknown config key '{key}' (known: {', '.join(top)})")
        hint = top[key]
        if dataclasses.is_dataclass(hint):
            if not isinstance(value, dict):
                raise ConfigError(f"{key}: expected a table, got {type(value).__name__}")
            fields = _section_types(hint)
            sub = {}
            for k, v in value.items():
                if k not in fields:
                    raise ConfigError(f"unknown config key '{key}.{k}' (known: {', '.join(fields)})")
                sub[k] = _coerce(v, fields[k], f"{key}.{k}")
            kwargs[key] = hint(**sub)
        else:
            kwargs[key] = _coerce(value, hint, key)
    cfg = Config(**kwargs)
    validate(cfg)
    return cfg


def to_dict(cfg: Config) -> dict:
    out = dataclasses.asdict(cfg)
    for section in out.values():  # TOML has no null: leave unset options out
        if isinstance(section, dict):
            for k in [k for k, v in section.items() if v is None]:
                del section[k]
    return out


def merge(base: dict, over: dict) -> dict:
    """Deep-merge over into a fresh copy of base."""
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = merge(out[k], v)
        else:
            out[k] = v
    return out


def parse_override(text: str) -> dict:
    """'ga.generations=20' -> {'ga': {'generations': 20}}; the value is TOML."""
    if "=" not in text:
        raise ConfigError(f"--set {text!r}: expected KEY=VALUE, e.g. ga.generations=20")
    key, raw = text.split("=", 1)
    key = key.strip()
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()  # a bare word is a string: --set takeoff.fitness=robust
    parts = key.split(".")
    if not all(parts):
        raise ConfigError(f"--set {text!r}: bad key {key!r}")
    out: dict = value
    for p in reversed(parts):
        out = {p: out}
    return out


def with_overrides(cfg: Config, overrides: typing.Sequence[str]) -> Config:
    """cfg with each 'KEY=VALUE' override applied in turn (as --set), validated."""
    return from_dict(merge_overrides(to_dict(cfg), overrides))


def merge_overrides(data: dict, overrides: typing.Sequence[str]) -> dict:
    """data with each 'KEY=VALUE' override merged over it in turn."""
    for text in overrides:
        data = merge(data, parse_override(text))
    return data


RANDOMIZE_AGGREGATES = ("mean", "min", "mean_worst")
RANDOMIZE_SAMPLINGS = ("uniform", "stratified")
MAX_START_PITCH_DEG = 5.0
MAX_START_FEMUR_DEG = 20.0  # phi1's lower limit in locust.xml (test_worlds checks they agree)
MAX_SLOPE_DEG = 20.0


def stage_fitness_kinds(stage: str) -> tuple[str, ...]:
    """The goal-directed stages have no paper formula to keep: approach (the default)
    or robust (fitness.py). The compose may also pay per jump (jumps: fitness.compose_jumps)."""
    if stage in TASK_STAGES:
        return TASK_FITNESS_KINDS
    return (*FITNESS_KINDS, "jumps") if stage == "compose" else FITNESS_KINDS


def validate_tasks(cfg: Config) -> None:
    for stage in TASK_STAGES:
        t = getattr(cfg, stage)
        if not 1 <= t.switch_every <= t.steps:
            raise ConfigError(f"{stage}.switch_every must lie in [1, {stage}.steps], got {t.switch_every}")
        if t.targets < 1 or t.eval_targets < 1:
            raise ConfigError(f"{stage}.targets and {stage}.eval_targets must be at least 1")
        lo, hi = t.distance
        if not 0.0 < lo <= hi:
            raise ConfigError(f"{stage}.distance must satisfy 0 < low <= high (m), got {[lo, hi]}")
        lo, hi = t.bearing_deg
        if not -180.0 <= lo <= hi <= 180.0:
            raise ConfigError(f"{stage}.bearing_deg must satisfy -180 <= low <= high <= 180, got {[lo, hi]}")
        if t.radius < 0 or t.speed < 0 or (t.speed > 0) != (t.radius > 0):
            raise ConfigError(
                f"{stage}.radius and {stage}.speed: both 0 (a still target) or both > 0, got {t.radius}, {t.speed}"
            )
        if not 0 <= t.rest_window <= t.steps:
            raise ConfigError(f"{stage}.rest_window must lie in [0, {stage}.steps], got {t.rest_window}")
        if not t.reach_bl > 0:
            raise ConfigError(f"{stage}.reach_bl must be > 0, got {t.reach_bl}")


def validate_turns(cfg: Config) -> None:
    t = cfg.takeoff
    if t.turn_of not in TURN_OF:
        raise ConfigError(f"takeoff.turn_of must be one of {', '.join(TURN_OF)}, got '{t.turn_of}'")
    if not t.pivot_worth > 0:
        raise ConfigError(f"takeoff.pivot_worth must be > 0, got {t.pivot_worth}")
    if not (math.isfinite(t.pivot_reach_m) and t.pivot_reach_m >= 0):
        raise ConfigError(f"takeoff.pivot_reach_m must be a number of metres >= 0, got {t.pivot_reach_m}")
    if t.body_heading_at not in BODY_HEADING_AT:
        raise ConfigError(
            f"takeoff.body_heading_at must be one of {', '.join(BODY_HEADING_AT)}, got '{t.body_heading_at}'"
        )
    for stage in TURNING_STAGES:
        commands = cfg.stage_commands(stage)
        if not commands:
            continue
        if cfg.controller.steering == "none":
            raise ConfigError(f'{stage}.turn_commands needs the steerable locust: set controller.steering = "split"')
        if any(not -1.0 <= u <= 1.0 for u in commands) or len(set(commands)) != len(commands):
            raise ConfigError(f"{stage}.turn_commands must be distinct values in [-1, 1], got {list(commands)}")
    if not t.turn_commands:
        return
    if t.fitness != "robust":
        raise ConfigError('takeoff.turn_commands scores with the robust take-off: set takeoff.fitness = "robust"')
    if not 0.0 < t.turn_deg <= 90.0:
        raise ConfigError(f"takeoff.turn_deg must lie in (0, 90], got {t.turn_deg}")
    if not 0.0 < t.turn_tolerance_deg <= 180.0:
        raise ConfigError(f"takeoff.turn_tolerance_deg must lie in (0, 180], got {t.turn_tolerance_deg}")


def validate_randomize(cfg: Config) -> None:
    r = cfg.randomize
    if r.draws < 0:
        raise ConfigError(f"randomize.draws must be >= 0 (0: off), got {r.draws}")
    if r.draws and cfg.worlds.count > 1:
        raise ConfigError("randomize.draws replaces the fixed worlds: set worlds.count = 1 with it")
    if r.aggregate not in RANDOMIZE_AGGREGATES:
        raise ConfigError(f"randomize.aggregate must be one of {', '.join(RANDOMIZE_AGGREGATES)}, got '{r.aggregate}'")
    if r.sampling not in RANDOMIZE_SAMPLINGS:
        raise ConfigError(f"randomize.sampling must be one of {', '.join(RANDOMIZE_SAMPLINGS)}, got '{r.sampling}'")
    for stage in ALL_STAGES:
        for key, known in (("aggregate", RANDOMIZE_AGGREGATES), ("sampling", RANDOMIZE_SAMPLINGS)):
            own = getattr(getattr(cfg, stage), key)
            if own and own not in known:
                raise ConfigError(f"{stage}.{key} must be one of {', '.join(known)} (or empty), got '{own}'")
    for stage in SELECTING_STAGES:
        c = getattr(cfg, stage)
        if c.select_worlds < 0 or c.select_candidates < 1:
            raise ConfigError(
                f"{stage}.select_worlds must be >= 0 and {stage}.select_candidates >= 1, got "
                f"{c.select_worlds} and {c.select_candidates}"
            )
        if c.select_bar not in SELECT_BARS:
            raise ConfigError(f"{stage}.select_bar must be one of {', '.join(SELECT_BARS)}, got '{c.select_bar}'")
        if c.select_worlds and not r.draws:
            raise ConfigError(f"{stage}.select_worlds scores in randomised worlds: set randomize.draws >= 1 with it")
    if cfg.takeoff.select_worlds and cfg.takeoff.turn_commands:
        raise ConfigError("takeoff.select_worlds replays one jump a world: it does not take takeoff.turn_commands")
    for name, floor in (("friction", 0.0), ("payload", -1.0), ("strength", 0.0)):
        lo, hi = getattr(r, name)
        if not floor < lo <= hi:
            raise ConfigError(f"randomize.{name} must be [low, high] with {floor} < low <= high, got {[lo, hi]}")
    for name, top in (
        ("start_posture", MAX_WORLD_OFFSET),
        ("start_pitch_deg", MAX_START_PITCH_DEG),
        ("start_femur_deg", MAX_START_FEMUR_DEG),
        ("slope_deg", MAX_SLOPE_DEG),
    ):
        if not 0.0 <= getattr(r, name) <= top:
            raise ConfigError(f"randomize.{name} must lie in [0, {top}], got {getattr(r, name)}")
    if r.start_femur_deg and not r.draws:
        raise ConfigError("randomize.start_femur_deg draws a start per world: set randomize.draws >= 1 with it")


def read_text(path) -> str:
    """A config or run file's text; ConfigError if it is a folder, unreadable or not UTF-8."""
    try:
        with open(path, encoding="utf-8") as f:
            return f.read()
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a UTF-8 text file") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a folder, not a file") from None
    except OSError as err:
        raise ConfigError(f"{path}: cannot read it ({err.strerror})") from None


def load(preset: str = "paper", path: str | None = None, overrides: typing.Sequence[str] = ()) -> Config:
    """Preset, then the TOML file, then each --set override, in that order."""
    if preset not in PRESETS:
        raise ConfigError(f"unknown preset '{preset}' (known: {', '.join(PRESETS)})")
    data = merge({}, PRESETS[preset])
    if path is not None:
        if not os.path.lexists(path):
            raise ConfigError(f"{path}: config file not found")
        try:
            data = merge(data, tomllib.loads(read_text(path)))
        except tomllib.TOMLDecodeError as err:
            raise ConfigError(f"{path}: not valid TOML: {err}") from None
    data = merge_overrides(data, overrides)
    try:
        return from_dict(data)
    except ConfigError as err:
        if path is None:
            raise
        raise ConfigError(f"{path} (with any --set): {err}") from None


def validate(cfg: Config) -> None:
    """Raise ConfigError naming the first key that breaks its rule. Pure: the
    filesystem is not consulted (a model file is checked where it is compiled)."""
    try:
        substeps_for(cfg.physics.timestep)
    except ValueError as err:
        raise ConfigError(str(err)) from None
    if cfg.physics.integrator not in (*INTEGRATORS, MODEL_INTEGRATOR):
        known = ", ".join((*INTEGRATORS, MODEL_INTEGRATOR))
        raise ConfigError(f"physics.integrator must be one of {known}, got '{cfg.physics.integrator}'")
    if cfg.physics.foot_condim not in FOOT_CONDIMS:
        known = ", ".join(map(str, FOOT_CONDIMS))
        raise ConfigError(f"physics.foot_condim must be one of {known}, got {cfg.physics.foot_condim}")
    tc = cfg.physics.contact_timeconst
    if tc != MODEL_TIMECONST and not tc >= 2 * cfg.physics.timestep:
        raise ConfigError(
            f"physics.contact_timeconst must be 0 (the model file's) or at least twice physics.timestep "
            f"({2 * cfg.physics.timestep:.6g} s), got {tc:g}"
        )
    w = cfg.worlds
    if (w.count - 1) * w.hind_start_offset > MAX_WORLD_OFFSET:
        raise ConfigError(
            f"worlds: the last world starts {(w.count - 1) * w.hind_start_offset:g} rad from the crouch "
            f"((count - 1) x hind_start_offset); at most {MAX_WORLD_OFFSET} is a small perturbation"
        )
    if substeps_for(cfg.physics.timestep) > MAX_SUBSTEPS:
        raise ConfigError(
            f"physics.timestep={cfg.physics.timestep!r} is {substeps_for(cfg.physics.timestep)} steps per control "
            f"step; at most {MAX_SUBSTEPS} (1/{round(MAX_SUBSTEPS / CONTROL_DT)} s)"
        )
    g = cfg.ga
    if not 4 <= g.population <= MAX_POPULATION:
        raise ConfigError(f"ga.population must lie in [4, {MAX_POPULATION}], got {g.population}")
    if g.generations < 1:
        raise ConfigError(f"ga.generations must be at least 1, got {g.generations}")
    for name in ("elite_frac", "crossover_frac", "blx_frac", "mutation_rate"):
        v = getattr(g, name)
        if not 0.0 <= v <= 1.0:
            raise ConfigError(f"ga.{name} must lie in [0, 1], got {v}")
    total = g.elite_frac + g.crossover_frac + g.blx_frac
    if total > 1.0 + 1e-12:
        raise ConfigError(f"ga.elite_frac + ga.crossover_frac + ga.blx_frac must not exceed 1, got {total:g}")
    if round(g.population * g.elite_frac) < 1:
        raise ConfigError(f"ga.elite_frac={g.elite_frac} keeps no elite at population {g.population}")
    if g.blx_alpha < 0:
        raise ConfigError(f"ga.blx_alpha must be >= 0, got {g.blx_alpha}")
    if not 1 <= g.tournament_size <= g.population:
        raise ConfigError(f"ga.tournament_size must lie in [1, ga.population], got {g.tournament_size}")
    if g.mutation_sigma <= 0:
        raise ConfigError(f"ga.mutation_sigma must be > 0, got {g.mutation_sigma}")
    if cfg.optimizer.kind not in OPTIMIZERS:
        raise ConfigError(f"optimizer.kind must be one of {', '.join(OPTIMIZERS)}, got '{cfg.optimizer.kind}'")
    for stage in ALL_STAGES:
        own = getattr(cfg, stage).optimizer
        if own and own not in OPTIMIZERS:
            raise ConfigError(f"{stage}.optimizer must be one of {', '.join(OPTIMIZERS)} (or empty), got '{own}'")
    kinds = {cfg.optimizer_kind(s) for s in ALL_STAGES}  # what some stage evolves with
    if not cfg.optimizer.sigma0 > 0:
        raise ConfigError(f"optimizer.sigma0 must be > 0, got {cfg.optimizer.sigma0}")
    if cfg.optimizer.restarts not in CMA_RESTARTS:
        raise ConfigError(
            f"optimizer.restarts must be one of {', '.join(CMA_RESTARTS)}, got '{cfg.optimizer.restarts}'"
        )
    if cfg.optimizer.restarts != "none" and "cmaes" not in kinds:
        raise ConfigError(
            "optimizer.restarts is CMA-ES's; the RCGA restarts with ga.restart_stagnation or ga.restart_diversity"
        )
    if cfg.ga.restart_stagnation > 0 and "cmaes" in kinds and cfg.optimizer.restarts == "none":
        raise ConfigError("ga.restart_stagnation with CMA-ES needs optimizer.restarts = restart or ipop")
    if cfg.ga.restart_diversity > 0 and "rcga" not in kinds:
        raise ConfigError("ga.restart_diversity is the RCGA's; CMA-ES restarts with optimizer.restarts")
    if cfg.ga.restart_stagnation < 0:
        raise ConfigError(f"ga.restart_stagnation must be >= 0 (0: never), got {cfg.ga.restart_stagnation}")
    if not 0.0 <= cfg.ga.restart_diversity < 1.0:
        raise ConfigError(f"ga.restart_diversity must lie in [0, 1) (0: never), got {cfg.ga.restart_diversity}")
    c = cfg.controller
    if not 1 <= c.hidden <= MAX_HIDDEN:
        raise ConfigError(f"controller.hidden must lie in [1, {MAX_HIDDEN}], got {c.hidden}")
    if c.steering not in STEERING:
        raise ConfigError(f"controller.steering must be one of {', '.join(STEERING)}, got '{c.steering}'")
    if c.mirror_turns not in MIRROR_TURNS:
        raise ConfigError(f"controller.mirror_turns must be one of {', '.join(MIRROR_TURNS)}, got '{c.mirror_turns}'")
    if c.mirror_turns != "none" and c.steering == "none":
        raise ConfigError('controller.mirror_turns needs the steerable locust: set controller.steering = "split"')
    if not 0 <= c.restore_steps <= MAX_STEPS:
        raise ConfigError(f"controller.restore_steps must lie in [0, {MAX_STEPS}] (0: off), got {c.restore_steps}")
    if len(c.max_delta_deg) != 5 or any(v <= 0 for v in c.max_delta_deg):
        raise ConfigError(f"controller.max_delta_deg must be 5 positive values, got {list(c.max_delta_deg)}")
    if not 0 < c.init_bound <= c.weight_bound:
        raise ConfigError(f"controller.init_bound must lie in (0, controller.weight_bound], got {c.init_bound}")
    lo, hi = c.temperature_bounds
    if not 0 < lo < hi:
        raise ConfigError(f"controller.temperature_bounds must satisfy 0 < low < high, got {[lo, hi]}")
    for stage in ALL_STAGES:
        s = getattr(cfg, stage)
        kinds = stage_fitness_kinds(stage)
        if s.fitness not in kinds:
            raise ConfigError(f"{stage}.fitness must be one of {', '.join(kinds)}, got '{s.fitness}'")
        if s.generations is not None and s.generations < 1:
            raise ConfigError(f"{stage}.generations must be at least 1, got {s.generations}")
        if not 1 <= s.steps <= MAX_STEPS:
            raise ConfigError(f"{stage}.steps must lie in [1, {MAX_STEPS}], got {s.steps}")
    if not 0.0 <= cfg.takeoff.upright_margin <= 0.5:
        raise ConfigError(f"takeoff.upright_margin must lie in [0, 0.5], got {cfg.takeoff.upright_margin}")
    if not 0.0 <= cfg.takeoff.height_exponent <= 1.0:
        raise ConfigError(f"takeoff.height_exponent must lie in [0, 1], got {cfg.takeoff.height_exponent}")
    if cfg.takeoff.height_exponent != 1.0 and cfg.takeoff.fitness != "robust":
        raise ConfigError('takeoff.height_exponent weighs the robust take-off: set takeoff.fitness = "robust"')
    validate_turns(cfg)
    validate_tasks(cfg)
    validate_randomize(cfg)
    if cfg.landing.steps <= cfg.takeoff.steps:
        raise ConfigError(
            f"landing.steps ({cfg.landing.steps}) must exceed takeoff.steps ({cfg.takeoff.steps}): "
            "the landing ANN acts after the take-off"
        )
    if not 0.0 <= cfg.landing.posture_weight < float("inf"):
        raise ConfigError(f"landing.posture_weight must be a finite number >= 0, got {cfg.landing.posture_weight}")
    if cfg.takeoff.cycles < 1:
        raise ConfigError(f"takeoff.cycles must be at least 1, got {cfg.takeoff.cycles}")
    if cfg.takeoff.cycle_commands not in CYCLE_COMMANDS:
        raise ConfigError(
            f"takeoff.cycle_commands must be one of {', '.join(CYCLE_COMMANDS)}, got '{cfg.takeoff.cycle_commands}'"
        )
    if cfg.takeoff.cycles > 1 and cfg.takeoff.fitness != "robust":
        raise ConfigError('takeoff.cycles above 1 is the robust take-off\'s: set takeoff.fitness = "robust"')
    if cfg.landing.cycles < 1:
        raise ConfigError(f"landing.cycles must be at least 1, got {cfg.landing.cycles}")
    if cfg.landing.cycles > 1 and cfg.landing.fitness != "robust":
        raise ConfigError('landing.cycles above 1 is the robust landing\'s: set landing.fitness = "robust"')
    if not 1 <= cfg.landing.rest_window <= cfg.landing.steps - cfg.takeoff.steps:
        raise ConfigError(
            f"landing.rest_window must lie in [1, landing.steps - takeoff.steps], got {cfg.landing.rest_window}"
        )
    if cfg.compose.switch_every < 1:
        raise ConfigError(f"compose.switch_every must be at least 1, got {cfg.compose.switch_every}")
    if not 1 <= cfg.compose.segments <= cfg.compose.steps:
        raise ConfigError(f"compose.segments must lie in [1, compose.steps], got {cfg.compose.segments}")
    if not (math.isfinite(cfg.compose.jump_cap_m) and cfg.compose.jump_cap_m > 0):
        raise ConfigError(f"compose.jump_cap_m must be a positive number of metres, got {cfg.compose.jump_cap_m}")
    if not (0.0 <= cfg.compose.jump_floor_m < cfg.compose.jump_cap_m):
        raise ConfigError(
            f"compose.jump_floor_m must be at least 0 and under compose.jump_cap_m "
            f"({cfg.compose.jump_cap_m} m), got {cfg.compose.jump_floor_m}"
        )
    if cfg.worlds.count < 1:
        raise ConfigError(f"worlds.count must be at least 1, got {cfg.worlds.count}")
    if not cfg.worlds.hind_start_offset > 0:
        raise ConfigError(f"worlds.hind_start_offset must be > 0 (rad), got {cfg.worlds.hind_start_offset}")
    if cfg.eval.backend not in BACKENDS:
        raise ConfigError(f"eval.backend must be one of {', '.join(BACKENDS)}, got '{cfg.eval.backend}'")
    if cfg.eval.control not in CONTROLS:
        raise ConfigError(f"eval.control must be one of {', '.join(CONTROLS)}, got '{cfg.eval.control}'")
    if cfg.eval.nthread < 0:
        raise ConfigError(f"eval.nthread must be >= 0, got {cfg.eval.nthread}")
    if cfg.seed < 0:
        raise ConfigError(f"seed must be >= 0, got {cfg.seed}")


# TOML basic strings: these characters escaped by name, other control characters as \\uXXXX
_TOML_ESCAPES = {"\\": "\\\\", '"': '\\"', "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}


def dumps_toml(cfg: Config) -> str:
    """The resolved config as TOML (flat tables, scalars and lists only)."""

    def fmt(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            return repr(v)
        if isinstance(v, int):
            return str(v)
        if isinstance(v, str):
            return (
                '"'
                + "".join(_TOML_ESCAPES.get(c) or (f"\\u{ord(c):04x}" if c < " " or c == "\x7f" else c) for c in v)
                + '"'
            )
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(fmt(x) for x in v) + "]"
        raise TypeError(v)

    data = to_dict(cfg)
    lines = [f"{k} = {fmt(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines += ["", f"[{k}]"] + [f"{kk} = {fmt(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


def loads_toml(text: str) -> Config:
    """A stored, resolved config; keys added since it was written keep their old
    meaning. Before physics.integrator existed, the packaged model integrated with
    implicitfast and a model file with its own <option>; before takeoff.upright_margin,
    the robust take-off's upright bar was a step; controller.mirror_turns was true or
    false before it had three values; before eval.control, the warp backend ran the
    controller on the host: so they replay and resume as trained."""
    data = tomllib.loads(text)
    physics = data.get("physics")
    if isinstance(physics, dict) and "integrator" not in physics:
        physics["integrator"] = MODEL_INTEGRATOR if physics.get("model_file") else "implicitfast"
    takeoff = data.get("takeoff")
    if isinstance(takeoff, dict) and "upright_margin" not in takeoff:
        takeoff["upright_margin"] = 0.0
    controller = data.get("controller")
    if isinstance(controller, dict) and isinstance(controller.get("mirror_turns"), bool):  # before average existed
        controller["mirror_turns"] = "flip" if controller["mirror_turns"] else "none"
    ev = data.get("eval")
    if isinstance(ev, dict) and ev.get("backend") == "warp" and "control" not in ev:
        ev["control"] = "host"
    return from_dict(data)
