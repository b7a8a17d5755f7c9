"""Config layering: defaults < --config files (in order) < --set < flags."""

from __future__ import annotations

import pytest
from pydantic import Field

from lookahead_cli.config import (
    CommandConfig,
    Options,
    SimulatorChoice,
    deep_merge,
    parse_set,
    resolve,
)
from lookahead_cli.errors import UserError
from tests.conftest import FAKE_SIM


class Inner(Options):
    lr: float = Field(1e-3, gt=0, description="Learning rate.")
    layers: list[int] = Field(default_factory=lambda: [64, 64], description="Widths.")


class Demo(CommandConfig):
    steps: int = Field(100, gt=0, description="Steps.")
    inner: Inner = Field(default_factory=Inner, description="Inner block.")
    sim: SimulatorChoice = Field(default_factory=SimulatorChoice, description="Simulator.")


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_deep_merge_nested_and_replace():
    a = {"x": {"y": 1, "z": 2}, "l": [1, 2]}
    b = {"x": {"y": 5}, "l": [3]}
    assert deep_merge(a, b) == {"x": {"y": 5, "z": 2}, "l": [3]}
    assert a == {"x": {"y": 1, "z": 2}, "l": [1, 2]}


def test_layer_order(tmp_path):
    f1 = write(tmp_path, "a.yaml", "steps: 5\ninner: {lr: 0.1}\n")
    f2 = write(tmp_path, "b.yaml", "steps: 7\n")
    cfg = resolve(Demo, [f1, f2], load_plugins=False).config
    assert (cfg.steps, cfg.inner.lr) == (7, 0.1)
    cfg = resolve(Demo, [f1, f2], ["steps=9"], load_plugins=False).config
    assert cfg.steps == 9
    cfg = resolve(Demo, [f1, f2], ["inner.lr=0.5"], {"steps": 11}, load_plugins=False).config
    assert (cfg.steps, cfg.inner.lr) == (11, 0.5)
    # A flag that was not given leaves the lower layers alone.
    cfg = resolve(Demo, [f1], None, {"steps": None}, load_plugins=False).config
    assert cfg.steps == 5


def test_set_values_are_typed():
    cfg = resolve(Demo, None, ["inner.layers=[8, 4]", "seed=3"], load_plugins=False).config
    assert cfg.inner.layers == [8, 4] and cfg.seed == 3
    assert parse_set("a.b=false") == (["a", "b"], False)


def test_bool_string_false_is_false():
    class B(CommandConfig):
        flag: bool = Field(True, description="A flag.")

    assert resolve(B, None, ["flag=False"], load_plugins=False).config.flag is False


def test_flag_conflicting_with_set_is_an_error():
    with pytest.raises(UserError, match="conflicts"):
        resolve(Demo, None, ["steps=3"], {"steps": 4}, load_plugins=False)
    assert resolve(Demo, None, ["steps=4"], {"steps": 4}, load_plugins=False).config.steps == 4


def test_unknown_set_path():
    with pytest.raises(UserError) as err:
        resolve(Demo, None, ["inner.momentum=0.9"], load_plugins=False)
    assert "unknown field 'inner.momentum'" in str(err.value) and "lr" in str(err.value)
    with pytest.raises(UserError, match="unknown field 'stepz'"):
        resolve(Demo, None, ["stepz=1"], load_plugins=False)


def test_validation_error_is_field_value_reason():
    with pytest.raises(UserError) as err:
        resolve(Demo, None, ["steps=-2"], load_plugins=False)
    assert str(err.value).startswith("steps: -2: ")
    with pytest.raises(UserError, match="device: 'tpu'"):
        resolve(Demo, None, ["device=tpu"], load_plugins=False)


def test_config_file_errors(tmp_path):
    with pytest.raises(UserError, match="config file not found"):
        resolve(Demo, [tmp_path / "missing.yaml"], load_plugins=False)
    bad = write(tmp_path, "bad.yaml", "steps: [1,\n")
    with pytest.raises(UserError, match="not valid YAML"):
        resolve(Demo, [bad], load_plugins=False)
    with pytest.raises(UserError, match="unknown field"):
        resolve(Demo, [write(tmp_path, "x.yaml", "nope: 1\n")], load_plugins=False)


def test_plugin_options_validated_and_filled(install_dist):
    install_dist("cfg-sim", "0.1", {"lookahead.simulators": {"cfgsim": "cfgsim_mod:FakeSim"}},
                 {"cfgsim_mod": FAKE_SIM})
    res = resolve(Demo, None, ["sim.name=cfgsim", "sim.options.density=4"])
    assert res.config.sim.options == {"density": 4.0, "object": "cube"}
    assert res.options("sim").density == 4.0
    with pytest.raises(UserError) as err:
        resolve(Demo, None, ["sim.name=cfgsim", "sim.options.density=-1"])
    assert str(err.value).startswith("sim.options.density: -1: ")
    with pytest.raises(UserError, match="sim.options.colour: unknown field"):
        resolve(Demo, None, ["sim.name=cfgsim", "sim.options.colour=red"])


def test_the_users_simulator_settings_lie_over_the_trained_runs():
    from lookahead_cli.config import SimOverride, lay_sim_over

    trained = SimulatorChoice(name="pybullet", options={"object": "egg", "physics": {"a": 1,
                                                                                    "b": 2}})
    same = lay_sim_over(trained, SimOverride(options={"physics": {"b": 3}, "density": 2.0}))
    assert same.name == "pybullet"
    assert same.options == {"object": "egg", "physics": {"a": 1, "b": 3}, "density": 2.0}
    assert trained.options["physics"] == {"a": 1, "b": 2}  # the trained run's is untouched
    # another simulator keeps the trained options it also declares (object, task...),
    # and its own defaults for the rest of its physics
    task = {"include_angular_velocity": True, "progress_scale": 20.0}
    trained = SimulatorChoice(name="pybullet", options={
        "object": "egg", "rolling_friction": 0.1, "task": task})
    other = lay_sim_over(trained, SimOverride(name="mujoco", options={"density": 2.0}))
    assert other.name == "mujoco"
    assert other.options == {"object": "egg", "task": task, "density": 2.0}
    # a simulator that is not installed: nothing carries over (resolving it says why)
    gone = lay_sim_over(trained, SimOverride(name="no-such-sim"))
    assert gone.options == {}
    # without a trained run: the default simulator
    alone = lay_sim_over(None, SimOverride(options={"object": "cube"}))
    assert alone.name == SimulatorChoice().name and alone.options == {"object": "cube"}
