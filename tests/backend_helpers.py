"""What every backend's containment test shares: one world driven unstable, and what
must then hold of the trial."""

import numpy as np

UNSTABLE = 2  # of 4 worlds


def drive_unstable(gain, bias, force, world: int = UNSTABLE) -> None:
    """Make one world's servos absurdly stiff and strong (its model fields, in place)."""
    gain[world, :, 0] *= 1e7
    bias[world, :, 1] *= 1e7
    force[world] *= 1e9


def assert_only_it_failed(exp, traj, ref, world: int = UNSTABLE) -> None:
    """That world failed, with NaN fitness; the others ran exactly as in the clean trial ref."""
    n = len(traj.failed)
    assert traj.failed.tolist() == [i == world for i in range(n)]
    keep = [i for i in range(n) if i != world]
    assert np.array_equal(traj.pos[keep], ref.pos[keep])
    fit = exp.fitness(traj)
    assert np.isnan(fit[world]) and np.all(np.isfinite(fit[keep]))
    assert np.array_equal(fit[keep], exp.fitness(ref)[keep])
