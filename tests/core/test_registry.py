"""Plugin discovery and loading, with real test-only distributions on sys.path."""

from __future__ import annotations

import pytest

from lookahead_cli import registry
from lookahead_cli.errors import UserError
from tests.conftest import FAKE_SIM


def test_builtin_plugins_are_listed_without_import():
    import sys

    names = {(e.kind, e.name) for e in registry.list_plugins()}
    assert {("simulator", "pybullet"), ("policy", "ppo"), ("dynamics", "mlp"),
            ("dynamics", "modular"), ("planner", "lookahead")} <= names
    assert all(e.distribution == "lookahead" for e in registry.list_plugins()
               if e.name in {"pybullet", "ppo", "mlp"})
    # Listing must not have imported a plugin module.
    registry.list_plugins()
    assert "fakesim_unimported" not in sys.modules


def test_third_party_plugin_is_discovered_and_loaded(install_dist):
    install_dist("fake-sim", "1.2.3", {"lookahead.simulators": {"fake": "fakesim_mod:FakeSim"}},
                 {"fakesim_mod": FAKE_SIM})
    entry = registry.find("simulator", "fake")
    assert (entry.distribution, entry.version, entry.target) == ("fake-sim", "1.2.3",
                                                                 "fakesim_mod:FakeSim")
    factory = registry.load("simulator", "fake")
    assert factory.summary == "A fake simulator for tests."
    assert factory.Options().density == 1.0


def test_listing_does_not_import(install_dist):
    import sys

    install_dist("lazy-sim", "0.1", {"lookahead.simulators": {"lazy": "lazy_mod:X"}},
                 {"lazy_mod": "import sys\nsys.modules['lazy_was_imported'] = sys\n"})
    assert any(e.name == "lazy" for e in registry.list_plugins("simulator"))
    assert "lazy_was_imported" not in sys.modules


def test_unknown_name_lists_available():
    with pytest.raises(UserError) as err:
        registry.find("simulator", "nosuch")
    msg = str(err.value)
    assert "unknown simulator plugin 'nosuch'" in msg and "pybullet" in msg


def test_import_failure_names_distribution_version_and_cause(install_dist):
    install_dist("broken-sim", "0.9", {"lookahead.simulators": {"broken": "broken_mod:F"}},
                 {"broken_mod": "raise RuntimeError('needs a GPU driver')\n"})
    with pytest.raises(UserError) as err:
        registry.load("simulator", "broken")
    msg = str(err.value)
    assert "broken-sim 0.9" in msg and "needs a GPU driver" in msg and "\n" not in msg


def test_duplicate_name_names_both(install_dist):
    install_dist("dup-a", "1.0", {"lookahead.simulators": {"twin": "dupa:FakeSim"}},
                 {"dupa": FAKE_SIM})
    install_dist("dup-b", "2.0", {"lookahead.simulators": {"twin": "dupb:FakeSim"}},
                 {"dupb": FAKE_SIM})
    with pytest.raises(UserError) as err:
        registry.load("simulator", "twin")
    msg = str(err.value)
    assert "dup-a 1.0" in msg and "dup-b 2.0" in msg


def test_wrong_factory_type_is_refused(install_dist):
    install_dist("odd-sim", "0.1", {"lookahead.simulators": {"odd": "odd_mod:thing"}},
                 {"odd_mod": "thing = 42\n"})
    with pytest.raises(UserError, match="is not a SimulatorPlugin"):
        registry.load("simulator", "odd")


def test_other_major_api_version_is_refused(install_dist):
    source = FAKE_SIM + "\nFakeSim.api_version = '2.0'\n"
    install_dist("future-sim", "3.0", {"lookahead.simulators": {"future": "future_mod:FakeSim"}},
                 {"future_mod": source})
    with pytest.raises(UserError) as err:
        registry.load("simulator", "future")
    assert "plugin API 2.0" in str(err.value) and "plugin API 1.0" in str(err.value)
