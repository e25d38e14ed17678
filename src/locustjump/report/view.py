"""`locustjump view`: replay a controller in mujoco.viewer, at real time."""

from __future__ import annotations

import time

from locustjump import creature
from locustjump.config import ALL_STAGES, CONTROL_DT
from locustjump.report.build import source


def show(run, stage: str | None, pretrained: str | None) -> None:
    import mujoco.viewer

    from locustjump import evaluate

    cfg, genomes, _, _ = source(run, pretrained)
    if pretrained:
        stage = evaluate.PRETRAINED_NAMES[pretrained][1]
    stage = stage or [s for s in ALL_STAGES if s in genomes][-1]
    _, _, qpos = evaluate.replay(cfg, stage, genomes, with_qpos=True)
    model = creature.build(cfg.physics).model
    data = mujoco.MjData(model)
    with mujoco.viewer.launch_passive(model, data) as v:
        while v.is_running():
            for q in qpos:
                if not v.is_running():
                    break
                data.qpos[:] = q
                mujoco.mj_forward(model, data)
                v.sync()
                time.sleep(CONTROL_DT)
