"""Training: determinism from one seed, and resume from a checkpoint."""

import dataclasses
import hashlib
import json

import numpy as np
import pytest
from train_helpers import Interrupting

from locustjump import backends, config, creature, experiments, fidelity, robustness, rollout, runs, train


def _train(cfg, tmp, stage="takeoff", frozen=None, backend=None):
    cr = creature.build(cfg.physics)
    be = backend or backends.make(cfg.eval, cr)
    g = train.train_stage(cfg, stage, tmp, frozen or {}, be)
    return g, (tmp / stage / "metrics.csv").read_bytes()


def test_same_seed_same_result_different_seed_different(tmp_path):
    cfg = config.load("tiny", overrides=["ga.generations=3"])
    g1, m1 = _train(cfg, tmp_path / "a")
    g2, m2 = _train(cfg, tmp_path / "b")
    assert np.array_equal(g1, g2) and m1 == m2
    other = config.load("tiny", overrides=["ga.generations=3", "seed=1"])
    g3, m3 = _train(other, tmp_path / "c")
    assert not np.array_equal(g1, g3) and m1 != m3


def test_thread_count_does_not_change_training(tmp_path):
    c1 = config.load("tiny", overrides=["ga.generations=3", "eval.nthread=1"])
    c2 = config.load("tiny", overrides=["ga.generations=3", "eval.nthread=2"])
    g1, m1 = _train(c1, tmp_path / "a")
    g2, m2 = _train(c2, tmp_path / "b")
    pop1 = runs.load_checkpoint(tmp_path / "a" / "takeoff" / "checkpoint.ckpt").population
    pop2 = runs.load_checkpoint(tmp_path / "b" / "takeoff" / "checkpoint.ckpt").population
    assert hashlib.sha256(pop1.tobytes()).hexdigest() == hashlib.sha256(pop2.tobytes()).hexdigest()
    assert np.array_equal(g1, g2) and m1 == m2


@pytest.mark.parametrize(
    "extra",
    [
        [],
        ["ga.restart_stagnation=1"],
        ["optimizer.kind=cmaes", "optimizer.restarts=ipop", "ga.restart_stagnation=1", "ga.generations=16"],
        ["randomize.draws=2", "randomize.friction=[0.8, 1.25]", "randomize.start_posture=0.005"],
        ["randomize.draws=2", "randomize.friction=[0.8, 1.25]", "optimizer.rescore_best=true"],
        ["randomize.draws=2", "randomize.friction=[0.8, 1.25]", "optimizer.rescore_best=true", "optimizer.kind=cmaes"],
    ],
    ids=["paper", "rcga-restarts", "cmaes-ipop", "randomised", "rescored", "cmaes-rescored"],
)
def test_resume_after_interrupt_matches_an_uninterrupted_run(tmp_path, extra):
    cfg = config.load("tiny", overrides=["ga.generations=5", *extra])
    g_ref, m_ref = _train(cfg, tmp_path / "ref")
    cr = creature.build(cfg.physics)
    with pytest.raises(KeyboardInterrupt):
        train.train_stage(cfg, "takeoff", tmp_path / "cut", {}, Interrupting(backends.make(cfg.eval, cr), 4))
    state = runs.load_checkpoint(tmp_path / "cut" / "takeoff" / "checkpoint.ckpt")
    assert state.generation == 3
    g, m = _train(cfg, tmp_path / "cut")
    assert np.array_equal(g, g_ref) and m == m_ref
    ref = runs.load_checkpoint(tmp_path / "ref" / "takeoff" / "checkpoint.ckpt")
    cut = runs.load_checkpoint(tmp_path / "cut" / "takeoff" / "checkpoint.ckpt")
    assert np.array_equal(cut.population, ref.population)
    assert (cut.improved_at, cut.restarts) == (ref.improved_at, ref.restarts)
    if "ga.restart_stagnation=1" in extra:  # a restart after any generation without a new best (CMA-ES: after 10)
        assert ref.restarts > 0


def test_corrupt_checkpoint_is_detected(tmp_path):
    cfg = config.load("tiny")
    _train(cfg, tmp_path)
    ck = tmp_path / "takeoff" / "checkpoint.ckpt"
    raw = bytearray(ck.read_bytes())
    raw[-10] ^= 0xFF
    ck.write_bytes(bytes(raw))
    with pytest.raises(runs.RunError, match="checkpoint.ckpt"):
        runs.load_checkpoint(ck)
    ck.write_bytes(bytes(raw[: len(raw) // 2]))
    with pytest.raises(runs.RunError, match="truncated or corrupted"):
        runs.load_checkpoint(ck)


class _Counting:
    def __init__(self, inner):
        self.inner, self.evaluated = inner, 0

    def evaluate(self, exp, genomes):
        self.evaluated += len(genomes)
        return self.inner.evaluate(exp, genomes)


def test_elites_are_not_evaluated_twice_and_keep_their_exact_fitness(tmp_path):
    cfg = config.load("tiny", overrides=["ga.generations=3", "ga.population=10"])  # 1 elite
    cr = creature.build(cfg.physics)
    inner = backends.make(cfg.eval, cr)
    counting = _Counting(inner)
    train.train_stage(cfg, "takeoff", tmp_path, {}, counting)
    assert counting.evaluated == 10 + 9 + 9
    state = runs.load_checkpoint(tmp_path / "takeoff" / "checkpoint.ckpt")
    exp = train.experiments.make(cfg, "takeoff")
    full, _ = inner.evaluate(exp, state.population)
    known = ~np.isnan(state.known_fitness)
    assert known.sum() == 1 and np.array_equal(full[known], state.known_fitness[known])


def test_progress_is_reported_to_the_callback_and_nothing_is_printed(tmp_path, capsys):
    cfg = config.load("tiny", overrides=["ga.generations=3"])
    events = []
    backend = backends.make(cfg.eval, creature.build(cfg.physics))
    train.train_stage(cfg, "takeoff", tmp_path, {}, backend, events.append)
    assert [e["generation"] for e in events] == [0, 1, 2]
    assert all(e["event"] == "generation" and e["stage"] == "takeoff" and e["total"] == 3 for e in events)
    rows = runs.read_metrics(tmp_path / "takeoff" / "metrics.csv")
    assert [e["best_ever"] for e in events] == [r["best_ever"] for r in rows]
    train.run_stages(cfg, tmp_path, ["takeoff"], events.append)
    assert events[-1] == {"event": "skip", "stage": "takeoff"}
    (tmp_path / "takeoff" / "result.json").unlink()
    more = config.load("tiny", overrides=["ga.generations=4"])
    train.run_stages(more, tmp_path, ["takeoff"], events.append)
    assert events[-2] == {"event": "resume", "stage": "takeoff", "generation": 3}
    assert events[-1]["generation"] == 3 and events[-1]["total"] == 4
    out = capsys.readouterr()
    assert out.out == "" and out.err == ""


def test_a_checkpoint_from_before_restarts_loads_with_none(tmp_path):
    """Checkpoints written before ga.restart_* existed lack improved_at and restarts."""
    from locustjump.optim import rcga

    st = rcga.init(rcga.GAParams(6, 0.2, 0.3, 0.3, 0.01, 0.5, 2, 0.1), rcga.make_rng(3), -np.ones(4), np.ones(4))
    st = rcga.GAState(st.population, 7, st.rng_state, st.best_genome, 0.5, None, 5, 2)
    path = tmp_path / "new.ckpt"
    runs.save_checkpoint(path, st)
    back = runs.load_checkpoint(path)
    assert (back.generation, back.improved_at, back.restarts) == (7, 5, 2)
    head, _, payload = path.read_bytes().partition(b"\n")
    meta = json.loads(head)
    for key in ("improved_at", "restarts", "sha256"):
        del meta[key]
    meta["sha256"] = runs._digest(meta, payload)
    old = tmp_path / "old.ckpt"
    old.write_bytes(json.dumps(meta, sort_keys=True).encode() + b"\n" + payload)
    back = runs.load_checkpoint(old)
    assert (back.generation, back.improved_at, back.restarts) == (7, 0, 0)
    np.testing.assert_array_equal(back.population, st.population)


def test_truncation_on_resume_keeps_the_generations_before_the_checkpoint(tmp_path):
    """IPOP's generations jump (a doubled population counts two): truncation goes by
    the generation field, not by the line count."""
    path = tmp_path / "metrics.csv"
    path.write_text(runs.METRICS_HEADER + "".join(f"{g},1,1,1,1,0.1,0\n" for g in (0, 1, 2, 4, 6, 10)))
    runs.truncate_rows(path, 6)
    assert [line.split(",")[0] for line in path.read_text().splitlines()[1:]] == ["0", "1", "2", "4"]
    assert path.read_text().startswith(runs.METRICS_HEADER)


class _Recording(_Counting):
    """Counts, and keeps the worlds each generation was scored in."""

    def __init__(self, inner):
        super().__init__(inner)
        self.frictions = []

    def evaluate(self, exp, genomes):
        self.frictions.append(tuple(exp.draws.friction))
        return super().evaluate(exp, genomes)


def test_randomised_training_draws_new_worlds_each_generation_and_rescores_the_elites(tmp_path):
    cfg = config.load(
        "tiny", overrides=["ga.generations=3", "ga.population=10", "randomize.draws=2", "randomize.friction=[0.5, 1.5]"]
    )
    rec = _Recording(backends.make(cfg.eval, creature.build(cfg.physics)))
    train.train_stage(cfg, "takeoff", tmp_path, {}, rec)
    assert rec.evaluated == 10 * 3  # the elite too: its fitness was of other worlds
    assert len(set(rec.frictions)) == 3 and all(len(f) == 2 for f in rec.frictions)


@pytest.mark.parametrize("kind", ["rcga", "cmaes"])
def test_rescore_best_scores_the_best_again_only_where_worlds_change(tmp_path, kind):
    over = ["ga.generations=3", "ga.population=10", f"optimizer.kind={kind}", "optimizer.rescore_best=true"]
    fixed = config.load("tiny", overrides=over)
    rec = _Counting(backends.make(fixed.eval, creature.build(fixed.physics)))
    train.train_stage(fixed, "takeoff", tmp_path / "fixed", {}, rec)
    assert not train.rescores_best(fixed, "takeoff")  # the same world every generation: nothing to score again
    plain = rec.evaluated
    drawn = config.load("tiny", overrides=[*over, "randomize.draws=2", "randomize.friction=[0.5, 1.5]"])
    rec = _Recording(backends.make(drawn.eval, creature.build(drawn.physics)))
    train.train_stage(drawn, "takeoff", tmp_path / "drawn", {}, rec)
    assert train.rescores_best(drawn, "takeoff")
    assert rec.evaluated == 10 * 3 + 2  # every genome each generation (RCGA: the elite too), and the best twice
    if kind == "rcga":
        assert plain == 10 + 2 * 9


@pytest.mark.parametrize("kind", ["rcga", "cmaes"])
def test_the_studys_evaluation_counts_include_the_rescored_best(tmp_path, kind):
    from locustjump import study

    over = ["ga.generations=3", "ga.population=10", f"optimizer.kind={kind}", "optimizer.rescore_best=true"]
    cfg = config.load("tiny", overrides=[*over, "randomize.draws=2", "randomize.friction=[0.5, 1.5]"])
    counts = []

    class PerGeneration(_Counting):
        def evaluate(self, exp, genomes):
            counts.append(len(genomes))
            return super().evaluate(exp, genomes)

    train.train_stage(cfg, "takeoff", tmp_path, {}, PerGeneration(backends.make(cfg.eval, creature.build(cfg.physics))))
    evals, _ = study.curve(tmp_path, "takeoff", cfg)
    assert list(evals) == list(np.cumsum(counts)) == [10, 21, 32]


def test_each_stage_evolves_with_its_own_optimiser(tmp_path):
    from locustjump.optim.cmaes import CMAES
    from locustjump.optim.rcga import RCGA

    cfg = config.load("tiny", overrides=["optimizer.kind=cmaes", "takeoff.optimizer=rcga", "ga.generations=2"])
    frozen = {s: np.zeros(experiments.genome_size(cfg, s)) for s in ("takeoff", "landing")}
    assert isinstance(train.strategy(cfg, experiments.make(cfg, "takeoff")), RCGA)
    assert isinstance(train.strategy(cfg, experiments.make(cfg, "compose", frozen)), CMAES)
    _train(cfg, tmp_path)  # its checkpoint is the RCGA's, as its stage asks: it resumes (here: is done)
    assert runs.checkpoint_kind(runs.load_checkpoint(tmp_path / "takeoff" / "checkpoint.ckpt")) == "rcga"
    _train(cfg, tmp_path)
    other = dataclasses.replace(cfg, takeoff=dataclasses.replace(cfg.takeoff, optimizer="cmaes"))
    with pytest.raises(runs.RunError, match="written by rcga, but the config asks for cmaes"):
        _train(other, tmp_path)


def test_choose_takes_the_most_survived_worlds_then_the_highest_finite_score_then_the_latest():
    assert train.choose([3, 5, 4], [0.9, 0.1, 0.8]) == 1  # survival first: a score does not buy it
    assert train.choose([5, 5, 4], [0.3, 0.7, 0.9]) == 1
    assert train.choose([2, 2, 2], [0.7, 0.2, 0.7]) == 2
    assert train.choose([0, 0, 0], [np.nan, 0.1, np.nan]) == 1
    assert train.choose([0, 0], [np.nan, np.nan]) == 1  # nothing to tell them apart: the last best so far
    # select_gate: one that fails the fidelity gate ranks below every one that passes, whatever it survives
    assert train.choose([5, 3, 4], [0.9, 0.1, 0.8], gate=[False, True, True]) == 2
    assert train.choose([5, 3, 4], [0.9, 0.1, 0.8], gate=[False, False, False]) == 0  # none passes: as without
    assert train.choose([5, 3, 4], [0.9, 0.1, 0.8], gate=[True, True, True]) == 0


def test_the_seed_bar_of_a_held_out_world_is_the_studys_own():
    good = {"failed": False, "n_jumps": 20, "overturned": False, "last3_over_first3": 0.5, "min_up": 0.3, "jumps": []}
    assert robustness.meets_seed_bar("compose", good)
    assert not robustness.meets_seed_bar("compose", good | {"n_jumps": 19})  # the robustness bar's 10 are not enough
    assert robustness.survives("compose", good | {"n_jumps": 19})
    assert not robustness.meets_seed_bar("compose", good | {"overturned": True})
    assert not robustness.meets_seed_bar("compose", good | {"last3_over_first3": 0.49})  # fading
    assert not robustness.meets_seed_bar("compose", good | {"last3_over_first3": None})
    assert not robustness.meets_seed_bar("compose", good | {"failed": True})
    jump = {"failed": False, "min_up": 0.5, "jumps": [{"distance_bl": 0.8}], "n_jumps": 1, "overturned": False}
    assert robustness.meets_seed_bar("takeoff", jump)
    assert not robustness.meets_seed_bar("takeoff", jump | {"jumps": [{"distance_bl": 0.79}]})
    assert not robustness.meets_seed_bar("takeoff", jump | {"jumps": []})
    assert not robustness.meets_seed_bar("takeoff", jump | {"min_up": 0.49})
    assert set(robustness.SELECT_BARS) == set(config.SELECT_BARS)
    with pytest.raises(config.ConfigError, match="compose.select_bar must be one of robustness, seed, got 'best'"):
        config.load("randomized", overrides=["compose.select_bar=best"])


def test_a_gated_choice_replays_each_candidate_through_the_fidelity_gate(tmp_path):
    cfg = config.load("tiny", overrides=[*_SELECT, "compose.select_gate=true", "compose.select_bar=seed"])
    best, frozen = _compose(cfg, tmp_path)
    folder = tmp_path / "compose"
    lines = (folder / train.SELECTION).read_text().splitlines()
    assert lines[0] == "generation,survives,score,chosen,gate"
    table = [line.split(",") for line in lines[1:]]
    candidates = np.load(folder / train.CHAMPIONS)[-3:, 1:]
    gate = [
        not fidelity.failures("compose", fidelity.replays(cfg, "compose", dict(frozen, compose=g))) for g in candidates
    ]
    assert [bool(int(t[4])) for t in table] == gate
    held_out = experiments.for_selection(experiments.make(cfg, "compose", frozen), cfg, 3).draws
    survives = [
        sum(
            robustness.meets_seed_bar("compose", t)
            for t in robustness.measure_worlds(cfg, "compose", dict(frozen, compose=g), held_out)
        )
        for g in candidates
    ]
    assert survives == [int(t[1]) for t in table]
    assert np.array_equal(best, candidates[train.choose(survives, [float(t[2]) for t in table], gate)])
    selected = json.loads((folder / "result.json").read_text())["selected"]
    assert selected["gate_passed"] == sum(gate) and selected["gate"] == gate[int(np.argmax([int(t[3]) for t in table]))]


_SELECT = [
    "ga.generations=4",
    "ga.population=8",
    "randomize.draws=2",
    "randomize.friction=[0.5, 1.5]",
    "optimizer.rescore_best=true",
    "compose.select_worlds=3",
    "compose.select_candidates=3",
]


def _compose(cfg, folder, backend=None):
    frozen = {s: np.full(experiments.genome_size(cfg, s), 0.1) for s in ("takeoff", "landing")}
    be = backend or backends.make(cfg.eval, creature.build(cfg.physics))
    return train.train_stage(cfg, "compose", folder, frozen, be), frozen


def test_compose_ends_with_the_best_of_its_bests_so_far_in_held_out_worlds(tmp_path):
    cfg = config.load("tiny", overrides=_SELECT)
    rec = _Recording(backends.make(cfg.eval, creature.build(cfg.physics)))
    best, frozen = _compose(cfg, tmp_path, rec)
    folder = tmp_path / "compose"
    rows = np.load(folder / train.CHAMPIONS)
    assert len(rows) >= 1 and list(rows[:, 0]) == sorted(set(rows[:, 0]))
    assert all(not np.array_equal(a[1:], b[1:]) for a, b in zip(rows[:-1], rows[1:], strict=True))  # each a new best
    final = runs.load_checkpoint(folder / "checkpoint.ckpt").best_genome
    assert np.array_equal(rows[-1, 1:], final)  # the last best so far is a candidate
    lines = (folder / train.SELECTION).read_text().splitlines()
    assert lines[0] == "generation,survives,score,chosen" and len(lines) - 1 == min(3, len(rows))
    table = [line.split(",") for line in lines[1:]]
    assert [int(t[3]) for t in table].count(1) == 1
    # scored again, independently and all in one batch, in the held-out worlds
    candidates = rows[-3:, 1:]
    exp = experiments.for_selection(experiments.make(cfg, "compose", frozen), cfg, 3)
    fitness, _ = backends.make(cfg.eval, creature.build(cfg.physics)).evaluate(exp, candidates)
    assert [runs.fmt(f) for f in fitness] == [t[2] for t in table]
    survives = [int(t[1]) for t in table]
    assert all(0 <= n <= 3 for n in survives)
    assert np.array_equal(best, candidates[train.choose(survives, fitness)])
    assert np.array_equal(np.load(folder / "best_genome.npy"), best)
    result = json.loads((folder / "result.json").read_text())["selected"]
    assert result["worlds"] == 3 and result["trials"] == 3 * len(candidates)
    # the held-out worlds: three, none of them one of the four generations'
    assert len(rec.frictions) == 4 and len(exp.draws) == 3
    assert not set(exp.draws.friction) & {f for fs in rec.frictions for f in fs}


def test_a_takeoff_can_end_with_the_most_upright_of_its_bests_so_far_in_held_out_worlds(tmp_path):
    cfg = config.load("tiny", overrides=[o.replace("compose.", "takeoff.") for o in _SELECT] + ["ga.generations=6"])
    be = backends.make(cfg.eval, creature.build(cfg.physics))
    best = train.train_stage(cfg, "takeoff", tmp_path, {}, be)
    folder = tmp_path / "takeoff"
    rows = np.load(folder / train.CHAMPIONS)
    assert len(rows) >= 1 and np.array_equal(rows[-1, 1:], runs.load_checkpoint(folder / "checkpoint.ckpt").best_genome)
    table = [line.split(",") for line in (folder / train.SELECTION).read_text().splitlines()[1:]]
    candidates = rows[-3:, 1:]
    assert len(table) == len(candidates)
    # each candidate's survivals, counted again trial by trial: upright throughout in a held-out world
    held_out = experiments.for_selection(experiments.make(cfg, "takeoff", {}), cfg, 3).draws
    survives = []
    for genome in candidates:
        trials = robustness.measure_worlds(cfg, "takeoff", {"takeoff": genome}, held_out)
        survives.append(sum(not t["failed"] and t["min_up"] >= 0.5 for t in trials))
    assert survives == [int(t[1]) for t in table]
    scores = [float(t[2]) for t in table]
    assert np.array_equal(best, candidates[train.choose(survives, scores)])
    assert json.loads((folder / "result.json").read_text())["selected"]["candidates"] == len(candidates)
    # the survival rule on hand-made trials: upright throughout, and a stable simulation
    assert robustness.survives("takeoff", {"failed": False, "min_up": 0.5, "n_jumps": 0, "overturned": False})
    assert not robustness.survives("takeoff", {"failed": False, "min_up": 0.49, "n_jumps": 1, "overturned": False})
    assert not robustness.survives("takeoff", {"failed": True, "min_up": 0.9, "n_jumps": 1, "overturned": False})
    assert robustness.survives("compose", {"failed": False, "min_up": 0.2, "n_jumps": 10, "overturned": False})
    assert not robustness.survives("compose", {"failed": False, "min_up": 0.9, "n_jumps": 9, "overturned": False})


class _InterruptAfter:
    """A real backend that, once its n-th evaluation has returned, sets the Ctrl-C event:
    the next rollout (here the final selection's) stops at its first step."""

    def __init__(self, inner, n):
        self.inner, self.n, self.calls = inner, n, 0

    def evaluate(self, exp, genomes):
        out = self.inner.evaluate(exp, genomes)
        self.calls += 1
        if self.calls == self.n:
            rollout.INTERRUPT.set()
        return out


@pytest.mark.parametrize("where", ["in-training", "in-the-selection"])
def test_a_resumed_compose_selects_what_an_uninterrupted_one_does(tmp_path, where):
    cfg = config.load("tiny", overrides=_SELECT)
    ref, _ = _compose(cfg, tmp_path / "ref")
    be = backends.make(cfg.eval, creature.build(cfg.physics))
    cut = Interrupting(be, 3) if where == "in-training" else _InterruptAfter(be, 4)  # 4 generations, then the choice
    try:
        with pytest.raises(KeyboardInterrupt):
            _compose(cfg, tmp_path / "cut", cut)
    finally:
        rollout.INTERRUPT.clear()
    assert not (tmp_path / "cut" / "compose" / "result.json").exists()
    generation = runs.load_checkpoint(tmp_path / "cut" / "compose" / "checkpoint.ckpt").generation
    assert generation == (2 if where == "in-training" else 4)
    best, _ = _compose(cfg, tmp_path / "cut")
    assert np.array_equal(best, ref)
    for name in (train.CHAMPIONS, train.SELECTION, "metrics.csv"):
        assert (tmp_path / "cut" / "compose" / name).read_bytes() == (tmp_path / "ref" / "compose" / name).read_bytes()


def test_without_select_worlds_compose_keeps_its_last_best_and_writes_no_champions(tmp_path):
    cfg = config.load("tiny", overrides=[o for o in _SELECT if not o.startswith("compose.select")])
    best, _ = _compose(cfg, tmp_path)
    assert np.array_equal(best, runs.load_checkpoint(tmp_path / "compose" / "checkpoint.ckpt").best_genome)
    assert not (tmp_path / "compose" / train.CHAMPIONS).exists()
