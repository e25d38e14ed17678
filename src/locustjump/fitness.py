"""Fitness functions: pure functions of a recorded trajectory, vectorised over N.

"paper" functions implement the paper's formulas as written, with our reading
of what it leaves open (docs/method.md). "robust" variants close the loopholes
that the paper's formulas leave (same file, same section).

Frames: the paper is y-up (PhysX); here z is up, so the paper's v_y is our v_z
and S_y is the z component of the torso's up axis.
"""

from __future__ import annotations

import numpy as np

from locustjump.config import BODY_HEADING_AT, TURN_OF
from locustjump.metrics import Trajectory, flights, min_flight_steps
from locustjump.tasks import wrap_angle

_TINY = 1e-9
TAKEOFF_UPRIGHT = 0.5  # robust take-off: S_y must stay at least this high for the whole trial
UPSIDE_DOWN_TILT = 2.0  # robust landing: the tilt term 1 - S_y of lying on the back (S_y = -1)


def overturned_since(up: np.ndarray) -> np.ndarray:
    """(N, T+1) bool: True at every sample from the first with S_y < 0 on. A robust
    fitness pays nothing for those samples, even once the torso is upright again:
    a somersault is not a jump."""
    return np.logical_or.accumulate(up < 0.0, axis=1)


def _finish(e: np.ndarray, traj: Trajectory) -> np.ndarray:
    e = np.where(traj.failed, np.nan, e)  # the GA ranks NaN worst
    return e


# ----- take-off --------------------------------------------------------------------------


def takeoff_paper(traj: Trajectory) -> np.ndarray:
    """E = D * H * S_y. D: horizontal distance from the start at the last step;
    H: highest torso height over the trial; S_y at the last step."""
    d = np.linalg.norm(traj.pos[:, -1, :2] - traj.pos[:, 0, :2], axis=1)
    h = traj.pos[:, :, 2].max(axis=1)
    return _finish(d * h * traj.up[:, -1], traj)


def upright_credit(min_up: np.ndarray, margin: float) -> np.ndarray:
    """The share of its jump a take-off keeps, from the lowest S_y of its trial:
    0 below TAKEOFF_UPRIGHT, rising linearly to 1 at TAKEOFF_UPRIGHT + margin.
    margin 0 is a step at the bar. A ramp pays for distance from the bar, where a
    gait that grazes it passes or fails on the integrator's rounding (docs/model.md)."""
    if margin <= 0.0:
        return (min_up >= TAKEOFF_UPRIGHT).astype(float)
    return np.clip((min_up - TAKEOFF_UPRIGHT) / margin, 0.0, 1.0)


def height_term(h: float, exponent: float) -> float:
    """H**exponent, and 0 for a jump that never rose above its start (even at exponent
    0, distance alone, a skim pays nothing). A projectile launched at speed v and angle
    a goes D ~ v**2 sin(2a) and rises H ~ v**2 sin(a)**2, so D * H**p is largest where
    tan(a)**2 = 2p + 1: 60 degrees at p = 1, 55 at 0.5, 45 at 0."""
    return h**exponent if h > 0.0 else 0.0


def takeoff_robust(traj: Trajectory, upright_margin: float = 0.0, height_exponent: float = 1.0) -> np.ndarray:
    """Credit only the first real jump, forward, landed upright, never tumbling.

    D: forward (x) distance of the first flight; H: its apex above the start
    height; D * height_term(H, height_exponent), times max(S_y, 0) at the last step.
    Without a flight, forward displacement and height gain at the last step count a
    tenth, so that generation 0 still has a gradient. Nothing at all if S_y fell below
    TAKEOFF_UPRIGHT at any sample: a somersault that lands upright earns 0.
    Times upright_credit(min S_y, upright_margin).
    """
    step, h, share = first_jump(traj)
    e = np.array([share[i] * max(step[i, 0], 0.0) * height_term(h[i], height_exponent) for i in range(len(h))])
    upright = upright_credit(traj.up.min(axis=1), upright_margin)
    return _finish(e * np.maximum(traj.up[:, -1], 0.0) * upright, traj)


def first_flights(traj: Trajectory) -> list:
    """Each trial's first real flight, (first airborne sample, first sample back on
    the ground), or None."""
    k = min_flight_steps(traj.dt)
    return [next(iter(flights(traj.contacts[i] == 0, k)), None) for i in range(traj.pos.shape[0])]


def first_jump(traj: Trajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Of each trial's first real flight: (its horizontal displacement (N, 2) from
    the last contact before to the first after, its apex above the start height
    (N,), 1); without a flight, (the displacement and height gain at the last step,
    0.1): what the robust take-offs pay for."""
    n = traj.pos.shape[0]
    step, h, share = np.zeros((n, 2)), np.zeros(n), np.ones(n)
    z0 = traj.pos[:, 0, 2]
    for i, span in enumerate(first_flights(traj)):
        if span:
            s, t = span
            step[i], h[i] = traj.pos[i, t, :2] - traj.pos[i, s - 1, :2], traj.pos[i, s:t, 2].max() - z0[i]
        else:
            step[i], h[i], share[i] = traj.pos[i, -1, :2] - traj.pos[i, 0, :2], traj.pos[i, :, 2].max() - z0[i], 0.1
    return step, h, share


def heading_credit(error: np.ndarray, tolerance: float) -> np.ndarray:
    """1 for a jump dead on its aim, falling linearly to 0 at `tolerance` rad off it."""
    return np.clip(1.0 - np.abs(error) / tolerance, 0.0, 1.0)


def takeoff_turn(
    traj: Trajectory,
    turn_deg: float,
    tolerance_deg: float,
    upright_margin: float = 0.0,
    turn_of: str = "flight",
    body_at: str = "touchdown",
    height_exponent: float = 1.0,
    pivot_worth: float = 0.005,
    pivot_reach_m: float = 0.0,
) -> np.ndarray:
    """The robust take-off of a steering skill: each trial's command u (traj.command
    at its first step) aims it u * turn_deg to the left of its start heading.

    As takeoff_robust, with "forward" read along the aim: D is the first flight's
    displacement projected on the aim (without a flight, the last step's, a tenth),
    times heading_credit of the angle between the aim and (turn_of) where the flight
    went ("flight"), the torso's heading at the flight's first sample back on the
    ground (at the last step without a flight; "body"), or both credits multiplied
    ("both"). So a straight jump earns a turning command little, and a jump the wrong
    way nothing; held against the body, a jump that veers but lands facing where it
    set off earns little too, since the next jump would not go the new way. body_at
    "end" reads the torso's heading at the last step instead of at touchdown, so that
    a spin on the ground after landing counts, for the turn or against it. H is
    weighed by height_term, as in takeoff_robust.

    turn_of "pivot": a trial at a turning command (u != 0) earns pivot_worth times
    heading_credit of the torso's heading at the last step against the aim, however
    far it moved (a turn on the spot), times S_y at the end and the upright credit as
    every trial; with pivot_reach_m > 0, also times 1 - the torso's net horizontal
    displacement / pivot_reach_m (at least 0). A trial at command 0 is scored as with
    "both"."""
    if turn_of not in TURN_OF:
        raise ValueError(f"turn_of must be one of {', '.join(TURN_OF)}, got {turn_of!r}")
    if body_at not in BODY_HEADING_AT:
        raise ValueError(f"body_at must be one of {', '.join(BODY_HEADING_AT)}, got {body_at!r}")
    aim = traj.yaw[:, 0] + np.deg2rad(turn_deg) * traj.command[:, 0]
    unit = np.stack([np.cos(aim), np.sin(aim)], axis=1)
    tolerance = np.deg2rad(tolerance_deg)
    step, h, share = first_jump(traj)
    spans = first_flights(traj)
    e = np.zeros(len(h))
    for i in range(len(h)):
        if turn_of == "pivot" and traj.command[i, 0] != 0.0:
            e[i] = pivot_worth * heading_credit(wrap_angle(traj.yaw[i, -1] - aim[i]), tolerance)
            if pivot_reach_m > 0.0:
                moved = float(np.linalg.norm(traj.pos[i, -1, :2] - traj.pos[i, 0, :2]))
                e[i] *= max(1.0 - moved / pivot_reach_m, 0.0)
            continue
        along = float(step[i] @ unit[i])
        credit = 1.0
        if turn_of != "body":  # flight, both, and pivot's command 0
            credit *= heading_credit(wrap_angle(np.arctan2(step[i, 1], step[i, 0]) - aim[i]), tolerance)
        if turn_of != "flight":
            landed = spans[i][1] if spans[i] and body_at == "touchdown" else -1
            credit *= heading_credit(wrap_angle(traj.yaw[i, landed] - aim[i]), tolerance)
        e[i] = share[i] * max(along, 0.0) * height_term(h[i], height_exponent) * credit
    upright = upright_credit(traj.up.min(axis=1), upright_margin)
    return _finish(e * np.maximum(traj.up[:, -1], 0.0) * upright, traj)


def takeoff_cycles(traj: Trajectory, fitness, starts: tuple[int, ...], steps: int) -> np.ndarray:
    """A trial of several take-offs (takeoff.cycles): the mean of `fitness` over each
    take-off's own window (`steps` from each of `starts`, read as a trial of its own:
    its aim and distance from where that take-off began). A take-off that begins after
    the first overturn (overturned_since) earns nothing, upright again or not."""
    over = overturned_since(traj.up)
    e = [np.where(over[:, s], 0.0, fitness(traj.window(s, s + steps))) for s in starts]
    return _finish(np.mean(e, axis=0), traj)


def takeoff_robust_settled(traj: Trajectory) -> np.ndarray:
    """(N,) bool: the robust take-off can earn nothing more, whatever follows: S_y
    has fallen below TAKEOFF_UPRIGHT, so upright_credit is 0 for any margin."""
    return traj.up.min(axis=1) < TAKEOFF_UPRIGHT


# ----- landing ---------------------------------------------------------------------------


def _rest_cost(traj: Trajectory, sl, posture_weight: float = 1.0) -> np.ndarray:
    """(|v_x| + |v_z|) + posture_weight sum_j |angle_j - initial angle_j| at the samples sl."""
    v = np.abs(traj.vel[:, sl, 0]) + np.abs(traj.vel[:, sl, 2])
    posture = np.abs(traj.angles[:, sl, :] - traj.angles[:, :1, :]).sum(axis=-1)
    return v + posture_weight * posture  # x 1.0 is exact: the default changes no bit


def landing_paper(traj: Trajectory) -> np.ndarray:
    """E = -((|v_x| + |v_z|) + sum |angle - initial|) / |S_y|, read at the last step."""
    cost = _rest_cost(traj, slice(-1, None))[:, 0]
    return _finish(-cost / np.maximum(np.abs(traj.up[:, -1]), _TINY), traj)


def landing_robust(
    traj: Trajectory, rest_window: int, posture_weight: float = 1.0, end: int | None = None
) -> np.ndarray:
    """As the paper, but averaged over the last rest_window steps, with a tilt term
    (1 - S_y) added to the cost, and divided by max(S_y, 0.05) rather than |S_y|:
    resting upside down, even perfectly still, costs 2 / 0.05 = 40. Every sample
    from the first overturn on (overturned_since) is costed as lying on the back,
    however upright it is again. posture_weight scales the joints' distance from
    the start (the crouch), where a composed gait's next take-off begins. end: the
    sample the window ends at (None: the trial's last)."""
    sl = slice(-rest_window, None) if end is None else slice(end + 1 - rest_window, end + 1)
    up = traj.up[:, sl]
    over = overturned_since(traj.up)[:, sl]
    tilt = np.where(over, UPSIDE_DOWN_TILT, 1.0 - up)
    cost = (_rest_cost(traj, sl, posture_weight) + tilt) / np.where(over, 0.05, np.maximum(up, 0.05))
    return _finish(-cost.mean(axis=1), traj)


def landing_cycles(traj: Trajectory, rest_window: int, posture_weight: float, ends: tuple[int, ...]) -> np.ndarray:
    """landing_robust of each landing of a trial of several take-off / landing cycles
    (landing.cycles), its window ending at that landing's last sample (ends), averaged:
    an overturn in one cycle costs its window and every later one as lying on the back."""
    return np.mean([landing_robust(traj, rest_window, posture_weight, end=e) for e in ends], axis=0)


# ----- continuous jumping ----------------------------------------------------------------


def compose_paper(traj: Trajectory) -> np.ndarray:
    """E = |v_x| |v_z| |S_y|, averaged over every control step of the trial."""
    v = traj.vel[:, 1:, :]
    e = np.abs(v[..., 0]) * np.abs(v[..., 2]) * np.abs(traj.up[:, 1:])
    return _finish(e.mean(axis=1), traj)


def compose_robust(traj: Trajectory, segments: int) -> np.ndarray:
    """Forward, airborne, upright speed, sustained over the whole trial.

    Per step: max(v_x, 0) * |v_z| * max(S_y, 0), counted only while airborne,
    and not at all from the first overturn on (overturned_since).
    The trial is cut into `segments` equal parts; E is the mean of the overall
    average and the worst segment's average, so fading late costs as much as
    failing early.
    """
    v = traj.vel[:, 1:, :]
    air = traj.contacts[:, 1:] == 0
    r = np.maximum(v[..., 0], 0.0) * np.abs(v[..., 2]) * np.maximum(traj.up[:, 1:], 0.0) * air
    r = r * ~overturned_since(traj.up)[:, 1:]
    parts = np.array_split(r, segments, axis=1)
    worst = np.min(np.stack([p.mean(axis=1) for p in parts], axis=1), axis=1)
    return _finish(0.5 * r.mean(axis=1) + 0.5 * worst, traj)


def compose_jumps(traj: Trajectory, segments: int, jump_cap_m: float, jump_floor_m: float = 0.0) -> np.ndarray:
    """Many jumps, each paid up to a cap: sustained jumping, not a few long leaps.

    Every flight (metrics.flights: airborne from a contact to a touchdown, at least
    MIN_FLIGHT_S) earns its forward distance, clipped to [0, jump_cap_m]; a flight
    that ends at or after the first overturn (overturned_since) earns nothing. The
    robust compose pays per step |v_x| |v_z|, which grows as the cube of the launch
    speed, so it favours a few long jumps with long waits between them over many
    shorter ones (docs/results.md). Under the cap a jump longer than it earns no
    more, and only jumping more often pays. A flight shorter than jump_floor_m earns
    nothing: a gait of bounces is fragile (docs/results.md). The trial is cut into `segments` equal
    parts by when each flight began; E is the mean of the parts' credits and the
    worst part's, in metres, so fading late costs as much as failing early.
    """
    n, samples = traj.up.shape
    over = overturned_since(traj.up)
    bounds = np.linspace(0, samples, segments + 1)
    e = np.zeros(n)
    for i in range(n):
        credit = np.zeros(segments)
        for start, end in flights(traj.contacts[i] == 0, min_flight_steps(traj.dt)):
            if over[i, end]:
                break  # this flight and every later one: after the overturn
            forward = traj.pos[i, end, 0] - traj.pos[i, start - 1, 0]
            part = min(int(np.searchsorted(bounds, start, side="right")) - 1, segments - 1)
            if forward >= jump_floor_m:
                credit[part] += np.clip(forward, 0.0, jump_cap_m)
        e[i] = 0.5 * credit.mean() + 0.5 * credit.min()
    return _finish(e, traj)


def compose_robust_settled(traj: Trajectory) -> np.ndarray:
    """(N,) bool: the robust compose fitness is fixed, whatever follows: the torso
    has overturned, and overturned_since pays nothing from then on."""
    return (traj.up < 0.0).any(axis=1)


# ----- goal-directed stages (issue 16) -----------------------------------------------------


def target_progress(traj: Trajectory) -> np.ndarray:
    """(N, T+1): how much of the way to its target each sample has come, 1 - d_t / d_0
    (d: the torso's horizontal distance to where the target is then), in [-1, 1];
    -1, the worst, at every sample from the first overturn on, upright again or not."""
    d = np.linalg.norm(traj.pos[:, :, :2] - traj.target, axis=2)
    p = np.clip(1.0 - d / np.maximum(d[:, :1], _TINY), -1.0, 1.0)
    return np.where(overturned_since(traj.up), -1.0, p)


def light_robust(traj: Trajectory) -> np.ndarray:
    """Toward a light, still or moving: the mean progress over the trial, so that
    getting there sooner, and staying near, earn more."""
    return _finish(target_progress(traj).mean(axis=1), traj)


def goal_robust(traj: Trajectory, rest_window: int) -> np.ndarray:
    """Reach the goal and stay there: (the mean progress over the trial + its mean
    over the last rest_window samples) / 2, so that a locust passing the goal or
    leaving it at the end earns less than one that stops on it."""
    p = target_progress(traj)
    end = p[:, -rest_window:].mean(axis=1) if rest_window else p.mean(axis=1)
    return _finish((p.mean(axis=1) + end) / 2.0, traj)


# The robust forms above charge a locust that hops past or away from its target more
# than one that stands still, so standing outscores hopping, and the first goal search
# settled on standing (docs/results.md, "The steerable locust"). The approach forms pay
# nothing for either: standing still is the floor of every upright locust, and any way
# toward the target pays.


def target_gain(traj: Trajectory) -> np.ndarray:
    """(N, T+1): target_progress floored at 0 while upright, so that going past the
    target or away from it costs nothing more than standing still; -1 at every sample
    from the first overturn on, as there."""
    return np.where(overturned_since(traj.up), -1.0, np.maximum(target_progress(traj), 0.0))


def light_approach(traj: Trajectory) -> np.ndarray:
    """Toward a light, still or moving: the mean gain over the trial."""
    return _finish(target_gain(traj).mean(axis=1), traj)


def goal_approach(traj: Trajectory, rest_window: int) -> np.ndarray:
    """Reach the goal and stay there: (the mean over the trial of the best gain so
    far + the mean gain over the last rest_window samples) / 2. A locust that hops
    past the goal keeps the first half (it came close), one that stops on it earns
    both halves."""
    g = target_gain(traj)
    best = np.where(g < 0.0, -1.0, np.maximum.accumulate(g, axis=1))  # g < 0: overturned, for good
    end = g[:, -rest_window:].mean(axis=1) if rest_window else g.mean(axis=1)
    return _finish((best.mean(axis=1) + end) / 2.0, traj)
