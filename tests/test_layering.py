import os

import numpy as np
import pytest

from fightdemo import quat
from fightdemo.layering import (
    CHANNELS,
    GROUPS,
    R_ANG,
    R_DIR,
    R_LEN,
    R_POS,
    R_VEL,
    BlendState,
    Layer,
    LayerConfigError,
    LazySeries,
    Series,
    deviation,
    history_in_root_space,
    layers_from_state,
    load_config,
    make_layer,
    mix,
    mix_fighters,
    parse_config,
    reload_if_changed,
    step_blend,
)
from fightdemo.layout import FUTURE_SAMPLES, FWD, GENERATOR_INPUT, POS, PRESENT, UP, VEL
from fightdemo.skeleton import KEY_JOINTS

RNG = np.random.default_rng(0)
K = {n: i for i, n in enumerate(KEY_JOINTS)}


def series(seed: int, yaw: float = 0.0) -> Series:
    """A valid random series: unit orthogonal axes, unit root directions."""
    rng = np.random.default_rng(seed)
    root = rng.normal(size=(FUTURE_SAMPLES, 8))
    a = rng.normal(size=FUTURE_SAMPLES) + yaw
    root[:, R_DIR[0]], root[:, R_DIR[1]] = np.sin(a), np.cos(a)
    keys = rng.normal(size=(FUTURE_SAMPLES, len(KEY_JOINTS), 12))
    q = quat.normalize(rng.normal(size=(FUTURE_SAMPLES, len(KEY_JOINTS), 4)))
    keys[..., FWD] = quat.rotate(q, np.array([0.0, 0.0, 1.0]))
    keys[..., UP] = quat.rotate(q, np.array([0.0, 1.0, 0.0]))
    return Series(root, keys)


def channel(s: Series, name: str) -> np.ndarray:
    return s.root if name == "root" else s.keys[:, K[name]]


CONFIG = parse_config(
    {
        "defaults": {"blend_in": 6, "blend_out": 4},
        "idle": {"priority": {"all": 0}, "gains": {"spine": 1.0}},
        "locomotion": {"priority": {"root": 1, "leg_l": 1, "leg_r": 1, "spine": 1, "arm_l": 1, "arm_r": 1}},
        "punch": {"priority": {"spine": 2, "arm_l": 2, "arm_r": 2, "Hand_L": 0}, "gains": {"arm_r": 0.5}},
        "kick": {"priority": {"leg_l": 3, "leg_r": 3, "spine": 3}, "gains": {"leg_r": 1.0}, "blend_in": 3},
        "sway": {"mode": "additive", "gains": {"Head": 1.0}},
    }
)


def test_override_walk_plus_punch():
    walk, punch = series(1), series(2)
    out = mix([make_layer(CONFIG, "locomotion", walk), make_layer(CONFIG, "punch", punch)])
    for g in ("root", "leg_l", "leg_r"):
        for c in GROUPS[g]:
            assert np.array_equal(channel(out, c), channel(walk, c)), c
    for c in GROUPS["arm_r"] + GROUPS["spine"] + ("LowerArm_L",):
        assert np.array_equal(channel(out, c), channel(punch, c)), c
    # order in the list does not matter, priorities do
    out2 = mix([make_layer(CONFIG, "punch", punch), make_layer(CONFIG, "locomotion", walk)])
    assert np.array_equal(out.keys, out2.keys) and np.array_equal(out.root, out2.root)
    # kick on top owns legs and spine, the punch keeps the arms
    kick = series(3)
    out3 = mix([make_layer(CONFIG, n, s) for n, s in (("locomotion", walk), ("punch", punch), ("kick", kick))])
    assert np.array_equal(channel(out3, "Foot_R"), channel(kick, "Foot_R"))
    assert np.array_equal(channel(out3, "Chest"), channel(kick, "Chest"))
    assert np.array_equal(channel(out3, "Hand_R"), channel(punch, "Hand_R"))
    assert np.array_equal(channel(out3, "root"), channel(walk, "root"))


def test_single_channel_priority_overrides_its_group():
    b = CONFIG.behaviour("punch")
    assert b.priorities[CHANNELS.index("Hand_L")] == 0 and b.priorities[CHANNELS.index("LowerArm_L")] == 2
    walk, punch = series(1), series(2)
    out = mix([make_layer(CONFIG, "locomotion", walk), make_layer(CONFIG, "punch", punch)])
    assert np.array_equal(channel(out, "Hand_L"), channel(walk, "Hand_L"))  # locomotion's 1 beats the punch's own 0
    assert np.array_equal(channel(out, "LowerArm_L"), channel(punch, "LowerArm_L"))
    assert not np.isfinite(b.priorities[CHANNELS.index("Foot_L")])


def test_unowned_channels_need_a_base():
    punch = series(2)
    with pytest.raises(ValueError, match="owned by no layer"):
        mix([make_layer(CONFIG, "punch", punch)])
    base = series(5)
    out = mix([make_layer(CONFIG, "punch", punch)], base=base)
    assert np.array_equal(channel(out, "Foot_L"), channel(base, "Foot_L"))
    assert np.array_equal(channel(out, "Hand_R"), channel(punch, "Hand_R"))


def test_blend_midpoint_keeps_axes_orthonormal():
    walk, punch = series(1), series(2)
    state = BlendState()
    for _ in range(10):
        state = step_blend(state, ["locomotion"], 1 / 30, CONFIG)
    for _ in range(3):  # blend_in 6 frames: half way after 3
        state = step_blend(state, ["locomotion", "punch"], 1 / 30, CONFIG)
    assert state.weights == pytest.approx({"locomotion": 1.0, "punch": 0.5})
    out = mix(layers_from_state(state, {"locomotion": walk, "punch": punch}, CONFIG))
    for c in GROUPS["arm_r"] + GROUPS["spine"]:
        a, b, m = channel(walk, c), channel(punch, c), channel(out, c)
        assert np.allclose(m[:, POS], (a[:, POS] + b[:, POS]) / 2) and np.allclose(
            m[:, VEL], (a[:, VEL] + b[:, VEL]) / 2
        )
    f, u = out.keys[..., FWD], out.keys[..., UP]
    assert np.allclose(np.linalg.norm(f, axis=-1), 1) and np.allclose(np.linalg.norm(u, axis=-1), 1)
    assert np.allclose(np.sum(f * u, axis=-1), 0, atol=1e-9)
    # rotations lie between the two: the angle to each is half of the total
    qa = quat.from_frame(walk.keys[..., FWD], walk.keys[..., UP], np.array([0, 0, 1.0]), np.array([0, 1.0, 0]))
    qb = quat.from_frame(punch.keys[..., FWD], punch.keys[..., UP], np.array([0, 0, 1.0]), np.array([0, 1.0, 0]))
    qm = quat.from_frame(f, u, np.array([0, 0, 1.0]), np.array([0, 1.0, 0]))

    def angle(p, q):
        return 2 * np.arccos(np.clip(np.abs(np.sum(p * q, axis=-1)), 0, 1))

    arm = K["Hand_R"]
    assert np.allclose(angle(qa[:, arm], qm[:, arm]), angle(qa[:, arm], qb[:, arm]) / 2, atol=1e-6)
    d = np.hypot(out.root[:, R_DIR[0]], out.root[:, R_DIR[1]])
    assert np.allclose(d, 1)
    assert np.array_equal(out.root, walk.root)  # the punch does not own the root


def test_ramp_reaches_one_after_the_configured_frames_and_fades_out():
    state = BlendState()
    ws = []
    for _ in range(3):
        state = step_blend(state, ["kick"], 1 / 30, CONFIG)
        ws.append(state.weights["kick"])
    assert ws == pytest.approx([1 / 3, 2 / 3, 1.0])
    for k in range(4):  # blend_out 4 frames (the default)
        assert "kick" in state.weights
        state = step_blend(state, [], 1 / 30, CONFIG)
        if k < 3:
            assert state.weights["kick"] == pytest.approx(1 - (k + 1) / 4)
    assert "kick" not in state.weights and state.active == ()
    with pytest.raises(LayerConfigError, match="unknown behaviour"):
        step_blend(state, ["jump"], 1 / 30, CONFIG)


def test_additive_offset_moves_exactly_the_selected_channels():
    walk, punch = series(1), series(2)
    off = np.array([0.1, -0.2, 0.3])
    plain = mix([make_layer(CONFIG, "locomotion", walk), make_layer(CONFIG, "punch", punch)])
    out = mix([make_layer(CONFIG, "locomotion", walk), make_layer(CONFIG, "punch", punch, 1.0, off)])
    moved = out.keys[..., POS] - plain.keys[..., POS]
    for c in KEY_JOINTS:
        expect = 0.5 * off if c in GROUPS["arm_r"] else np.zeros(3)
        assert np.allclose(moved[:, K[c]], expect, atol=1e-12), c
    assert np.array_equal(out.keys[..., FWD], plain.keys[..., FWD]) and np.array_equal(out.root, plain.root)
    # a negative height offset on the kicking leg: a low kick; the weight scales the offset
    kick = series(3)
    low = mix(
        [make_layer(CONFIG, "locomotion", walk), make_layer(CONFIG, "kick", kick, 0.5, np.array([0.0, -0.3, 0.0]))]
    )
    assert np.allclose(
        low.keys[:, K["Foot_R"], POS] - (0.5 * kick.keys[:, K["Foot_R"], POS] + 0.5 * walk.keys[:, K["Foot_R"], POS]),
        [0, -0.15, 0],
    )
    # a root gain moves the root positions by the offset's x, z
    ly = Layer("push", None, 1.0, gains=np.eye(len(CHANNELS))[0], offset=off)
    r = mix([make_layer(CONFIG, "idle", walk), ly])
    assert np.allclose(r.root[:, R_POS] - walk.root[:, R_POS], off[[0, 2]])


def test_additive_series_adds_a_deviation():
    idle, sway = series(1), series(7)
    dev = deviation(sway)
    assert np.allclose(dev.keys.mean(axis=0), 0)
    out = mix([make_layer(CONFIG, "idle", idle), make_layer(CONFIG, "sway", dev)])
    h = K["Head"]
    assert np.allclose(out.keys[:, h, POS], idle.keys[:, h, POS] + dev.keys[:, h, POS])
    others = [k for k in range(len(KEY_JOINTS)) if k != h]
    assert np.array_equal(out.keys[:, others], idle.keys[:, others])
    f, u = out.keys[:, h, FWD], out.keys[:, h, UP]
    assert np.allclose(np.linalg.norm(f, axis=-1), 1) and np.allclose(np.sum(f * u, axis=-1), 0, atol=1e-9)


def test_default_config_loads_and_layers_as_designed():
    cfg = load_config()
    for name in ("idle", "locomotion", "punch", "kick", "signature", "avoid", "hit_reaction", "targeting"):
        cfg.behaviour(name)
    pri = {n: b.priorities for n, b in cfg.behaviours.items()}
    arm, leg, root = CHANNELS.index("Hand_R"), CHANNELS.index("Foot_L"), CHANNELS.index("root")
    assert pri["punch"][arm] > pri["locomotion"][arm] > pri["idle"][arm]
    assert pri["locomotion"][leg] > pri["punch"][leg] and pri["locomotion"][root] > pri["punch"][root]
    assert pri["kick"][leg] > pri["locomotion"][leg]
    assert all(pri["hit_reaction"].min() > p[np.isfinite(p)].max() for n, p in pri.items() if n != "hit_reaction")
    assert cfg.behaviour("punch").gains[arm] > 0


@pytest.mark.parametrize(
    "text, key",
    [
        ("[punch]\npriority = { arm_x = 2 }\n", "punch.priority.arm_x"),
        ("[punch]\npriority = { arm_r = 'high' }\n", "punch.priority.arm_r"),
        ("[punch]\ngains = { Hand_Q = 1.0 }\n", "punch.gains.Hand_Q"),
        ("[punch]\nblend_in = -1\n", "punch.blend_in"),
        ("[punch]\npriorty = { arm_r = 2 }\n", "punch.priorty"),
        ("[punch]\nmode = 'multiply'\n", "punch.mode"),
        ("[defaults]\nblend_in = true\n", "defaults.blend_in"),
        ("punch = 3\n", "punch"),
        ("[avoid]\nmodule = 'neural'\n", "avoid.module"),
        ("[punch]\nmodule = 'learned'\n", "punch.module"),
    ],
)
def test_config_errors_name_the_file_and_key(tmp_path, text, key):
    p = tmp_path / "layers.toml"
    p.write_text(text)
    with pytest.raises(LayerConfigError) as e:
        load_config(p)
    assert str(p) in str(e.value) and key in str(e.value) and e.value.key == key


def test_config_file_errors(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[punch\n")
    with pytest.raises(LayerConfigError, match="invalid TOML") as e:
        load_config(p)
    assert str(p) in str(e.value)
    with pytest.raises(LayerConfigError, match="cannot read"):
        load_config(tmp_path / "missing.toml")
    p.write_text("[punch]\npriority = { arm_r = 2 }\n")
    with pytest.raises(LayerConfigError, match="unknown behaviour") as e:
        load_config(p).behaviour("kick")
    assert str(p) in str(e.value) and "kick" in str(e.value)


def test_hot_reload_picks_up_a_changed_file(tmp_path):
    p = tmp_path / "layers.toml"
    p.write_text("[punch]\npriority = { arm_r = 2 }\nblend_in = 3\n")
    cfg = load_config(p)
    assert reload_if_changed(cfg) is cfg
    p.write_text("[punch]\npriority = { arm_r = 7 }\nblend_in = 5\n")
    st = os.stat(p)
    os.utime(p, ns=(st.st_atime_ns, cfg.mtime_ns + 1_000_000_000))
    new = reload_if_changed(cfg)
    assert new is not cfg and new.behaviour("punch").blend_in == 5
    assert new.behaviour("punch").priorities[CHANNELS.index("Hand_R")] == 7
    assert reload_if_changed(new) is new


def test_generator_input_puts_history_first_then_the_mix():
    from fightdemo.character import generator_inputs, initial_state, past_control

    fut = series(4)
    states = [initial_state(root_yaw=0.3), initial_state(root_pos=np.array([1.0, 0.0, 2.0]))]
    x = generator_inputs(states, [fut, fut])
    root, keys = GENERATOR_INPUT.get(x, "control_root"), GENERATOR_INPUT.get(x, "control_keys")
    assert root.shape == (2, 13, 8) and keys.shape == (2, 13, 11, 12)
    for k, st in enumerate(states):
        past_root, past_keys = past_control(st)
        assert np.allclose(root[k, :PRESENT], past_root, atol=1e-6) and np.allclose(
            keys[k, :PRESENT], past_keys, atol=1e-6
        )
        back = Series.from_control(root[k], keys[k])
        assert np.allclose(back.root, fut.root, atol=1e-6) and np.allclose(back.keys, fut.keys, atol=1e-6)


def test_history_into_the_current_root_space():
    # the fighter stands at (1, 0, 2) facing +X (yaw 90 degrees); a sample 1 m in front of it, facing the same way
    yaw = np.pi / 2
    keys = np.zeros((1, 11, 12))
    keys[..., POS] = [2.0, 1.0, 2.0]
    keys[..., FWD] = [1.0, 0.0, 0.0]
    keys[..., UP] = [0.0, 1.0, 0.0]
    keys[..., VEL] = [0.5, 0.0, 0.0]
    root, k = history_in_root_space(
        np.array([[2.0, 0.0, 2.0]]),
        np.array([yaw + 0.1]),
        np.array([[1.0, 0.0, 0.0]]),
        np.array([3.0]),
        keys,
        np.array([1.0, 0.0, 2.0]),
        yaw,
        4.0,
    )
    assert (
        np.allclose(k[0, 0, POS], [0, 1, 1])
        and np.allclose(k[0, 0, FWD], [0, 0, 1])
        and np.allclose(k[0, 0, VEL], [0, 0, 0.5])
    )
    assert np.allclose(root[0, R_POS], [0, 1]) and np.allclose(root[0, R_DIR], [np.sin(0.1), np.cos(0.1)])
    assert np.allclose(root[0, R_VEL], [0, 1]) and np.isclose(root[0, R_LEN], -1) and np.isclose(root[0, R_ANG], 0.1)


def test_lazy_series_is_made_once_when_read_and_skipped_when_overridden():
    calls = []
    a, b = series(1), series(2)

    def make():
        calls.append(1)
        return a.root.astype(np.float32), a.keys.astype(np.float32)

    lazy = LazySeries(make)
    cfg = parse_config({"idle": {"priority": {"all": 0}}, "locomotion": {"priority": {"all": 1}}})
    out = mix(layers_from_state(BlendState({"idle": 1.0, "locomotion": 1.0}), {"idle": lazy, "locomotion": b}, cfg))
    assert calls == [] and np.array_equal(out.root, b.root)  # fully overridden: never made
    out = mix(layers_from_state(BlendState({"idle": 1.0, "locomotion": 0.5}), {"idle": lazy, "locomotion": b}, cfg))
    assert (
        calls == [1]
        and lazy.root.dtype == np.float64
        and np.array_equal(lazy.keys, a.keys.astype(np.float32).astype(float))
    )
    lazy.root, lazy.keys  # noqa: B018 (read again: made once)
    assert calls == [1] and isinstance(lazy, Series)
    with pytest.raises(AttributeError):
        lazy.other  # noqa: B018


def test_mix_fighters_is_mix_of_each_fighter():
    """The compiled mix over all fighters gives each fighter's :func:`mix`: ramps, ties between equal priorities (the
    later layer on top), offsets, one layer alone, three owners of the root ramping at once (the Python mix redoes
    that fighter); an additive-mode layer takes the Python mix."""
    cfg = parse_config(
        {
            "idle": {"priority": {"all": 0}, "gains": {"spine": 1.0, "arm_l": 0.5}},
            "locomotion": {"priority": {"all": 1}, "gains": {"spine": 1.0}},
            "punch": {"priority": {"spine": 2, "arm_l": 2, "arm_r": 2, "Hips": 0.5}, "gains": {"arm_r": 1.0}},
            "kick": {"priority": {"root": 0.5, "spine": 2, "leg_l": 3}, "gains": {"root": 0.3, "leg_l": 1.0}},
            "avoid": {"priority": {"all": 1}},
            "taunt": {"priority": {}, "gains": {"spine": 1.0}, "mode": "additive"},
        }
    )
    rng = np.random.default_rng(7)
    cases = [
        ({"idle": 1.0}, {}),
        ({"idle": 1.0, "locomotion": 1.0, "punch": 1.0}, {"punch": np.array([0.1, -0.2, 0.0])}),
        ({"idle": 1.0, "locomotion": 0.4}, {"idle": np.array([0.0, 0.3, 0.0])}),
        ({"locomotion": 1.0, "idle": 1.0, "avoid": 1.0}, {}),  # equal priorities: the later layer wins
        ({"idle": 1.0, "locomotion": 0.7, "kick": 0.25, "punch": 0.5}, {"kick": np.array([-0.1, 0.05, 0.2])}),
        ({"idle": 0.3, "avoid": 0.6, "locomotion": 1.0}, {"idle": np.array([-0.0, 0.0, 0.0])}),
        ({"kick": 0.5, "idle": 1.0, "locomotion": 0.6, "avoid": 0.3}, {}),  # root: idle, kick, then two ramps over it
        ({"idle": 1.0, "taunt": 0.5}, {}),  # additive mode: the Python mix
    ]
    blends, all_series, offsets, want = [], [], [], []
    for k, (weights, offs) in enumerate(cases * 3):
        sr = {n: series(100 * k + j) for j, n in enumerate(weights)}
        w = {n: float(v) if k < len(cases) else float(min(1.0, v * rng.uniform(0.5, 1.5))) for n, v in weights.items()}
        b = BlendState(w, tuple(w))
        blends.append(b)
        all_series.append(sr)
        offsets.append(offs)
        want.append(mix(layers_from_state(b, sr, cfg, offs)))
    got = mix_fighters(blends, all_series, offsets, cfg)
    for g, m in zip(got, want, strict=True):
        assert np.array_equal(g.keys, m.keys) and np.array_equal(g.root, m.root)
    # a walk at full weight over the idle layer on every channel: the idle series is never made
    made = []
    lazy = LazySeries(lambda: (made.append(1), (series(1).root, series(1).keys))[1])
    b = BlendState({"idle": 1.0, "locomotion": 1.0}, ("idle", "locomotion"))
    (out,) = mix_fighters([b], [{"idle": lazy, "locomotion": series(2)}], [{}], cfg)
    assert not made and np.array_equal(out.keys, series(2).keys)
    with pytest.raises(ValueError, match="owned by no layer"):
        mix_fighters([BlendState({"punch": 1.0}, ("punch",))], [{"punch": series(3)}], [{}], cfg)


def test_settled_blend_stays_and_a_new_behaviour_still_ramps_in():
    settled = BlendState({"idle": 1.0, "locomotion": 1.0}, ("idle", "locomotion"))
    assert step_blend(settled, ["idle", "locomotion"], 1 / 30, CONFIG) is settled
    more = step_blend(settled, ["idle", "locomotion", "punch"], 1 / 30, CONFIG)
    assert more.weights["punch"] == pytest.approx(1 / 6) and more.active == ("idle", "locomotion", "punch")
    less = step_blend(settled, ["idle"], 1 / 30, CONFIG)
    assert less.weights["locomotion"] == pytest.approx(1 - 1 / 4) and less.active == ("idle",)
