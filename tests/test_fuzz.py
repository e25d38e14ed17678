"""Property-based tests: every input is accepted and valid, or refused with the
documented error type; never a crash."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from locustjump import config, runs
from locustjump.controllers import lower_layout, upper_layout
from locustjump.optim.rcga import GAState

SECTIONS = {
    name: list(config._section_types(hint))
    for name, hint in config._section_types(config.Config).items()
    if name != "seed"
}

scalars = st.one_of(
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.text(max_size=12),
    st.lists(st.floats(-10, 10), max_size=6),
    st.none(),
)


@st.composite
def config_dicts(draw):
    data = {}
    for section in draw(st.lists(st.sampled_from(sorted(SECTIONS) + ["bogus"]), max_size=4, unique=True)):
        keys = SECTIONS.get(section, ["x"]) + ["unknown_key"]
        data[section] = {k: draw(scalars) for k in draw(st.lists(st.sampled_from(keys), max_size=4, unique=True))}
    if draw(st.booleans()):
        data["seed"] = draw(scalars)
    return data


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(config_dicts())
def test_any_config_is_valid_or_a_config_error(data):
    clean = {
        k: ({kk: vv for kk, vv in v.items() if vv is not None} if isinstance(v, dict) else v) for k, v in data.items()
    }
    clean = {k: v for k, v in clean.items() if v is not None}
    try:
        cfg = config.from_dict(clean)
    except config.ConfigError as err:
        assert str(err) and "\n" not in str(err)
        return
    config.validate(cfg)
    assert config.loads_toml(config.dumps_toml(cfg)) == cfg


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=40))
def test_any_override_text_is_valid_or_a_config_error(text):
    try:
        cfg = config.load("tiny", overrides=[text])
    except config.ConfigError as err:
        assert str(err)
        return
    config.validate(cfg)


genome_arrays = st.one_of(
    st.integers(0, 3)
    .flatmap(lambda nd: st.lists(st.integers(0, 300), min_size=nd, max_size=nd).map(tuple))
    .flatmap(
        lambda shape: (
            st.just(np.full(shape, 0.5))
            if np.prod(shape, dtype=int) > 10**5
            else st.builds(lambda s: np.random.default_rng(0).normal(size=s), st.just(shape))
        )
    ),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=261, max_size=261).map(np.array),
)


@settings(max_examples=200, deadline=None)
@given(genome_arrays)
def test_any_genome_array_is_valid_or_refused_with_shapes(g):
    for layout in (lower_layout(), upper_layout()):
        try:
            out = layout.check(g)
        except ValueError as err:
            msg = str(err)
            assert f"(N, {layout.size})" in msg or "non-finite" in msg
            continue
        assert out.ndim == 2 and out.shape[1] == layout.size and np.all(np.isfinite(out))


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=4000))
def test_random_bytes_genome_file_is_refused_cleanly(tmp_path, blob):
    p = tmp_path / "g.npy"
    p.write_bytes(blob)
    with pytest.raises(runs.RunError, match="g.npy"):
        runs.load_genome(p, 261)


def _checkpoint_bytes(tmp_path):
    state = GAState(np.arange(12.0).reshape(3, 4), 7, np.random.default_rng(1).bit_generator.state, np.zeros(4), 1.5)
    p = tmp_path / "c.ckpt"
    runs.save_checkpoint(p, state)
    return p.read_bytes()


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.data())
def test_corrupted_checkpoint_is_detected(tmp_path, data):
    raw = bytearray(_checkpoint_bytes(tmp_path))
    kind = data.draw(st.sampled_from(["flip", "truncate", "random"]))
    if kind == "flip":
        i = data.draw(st.integers(0, len(raw) - 1))
        raw[i] ^= data.draw(st.integers(1, 255))
    elif kind == "truncate":
        raw = raw[: data.draw(st.integers(0, len(raw) - 1))]
    else:
        raw = bytearray(data.draw(st.binary(max_size=2000)))
    p = tmp_path / "bad.ckpt"
    p.write_bytes(bytes(raw))
    try:
        state = runs.load_checkpoint(p)
    except runs.RunError as err:
        assert "bad.ckpt" in str(err)
        return
    # only a change that leaves the JSON header's meaning intact (whitespace) passes
    assert np.array_equal(state.population, np.arange(12.0).reshape(3, 4))
    assert state.generation == 7 and state.best_fitness == 1.5
