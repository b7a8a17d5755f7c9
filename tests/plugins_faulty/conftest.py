"""Fixtures: the ``lookahead-faulty`` distribution (``faulty_plugins.py``) installed
through entry points, as a third party's package would be."""

from __future__ import annotations

from pathlib import Path

import pytest

SOURCE = (Path(__file__).parent / "faulty_plugins.py").read_text()
MODULE = "lookahead_faulty_plugins"
DIST, VERSION = "lookahead-faulty", "0.3"

SIMULATORS = {
    "honest": "HonestSim",
    "dishonest": "DishonestSim",
    "nondeterministic": "NondeterministicSim",
    "wrong-final": "WrongFinalSim",
    "renamed": "RenamedSim",
    "raising": "RaisingSim",
    "badquat": "BadQuatSim",
    "badshortcut": "BadShortcutSim",
}


@pytest.fixture
def faulty(install_dist):
    """Install ``lookahead-faulty 0.3``; returns its label for simulator ``name``."""
    install_dist(DIST, VERSION, {
        "lookahead.simulators": {n: f"{MODULE}:{c}" for n, c in SIMULATORS.items()},
        "lookahead.policies": {"steady": f"{MODULE}:SteadyPolicyPlugin",
                               "wild": f"{MODULE}:WildPolicyPlugin",
                               "crashing": f"{MODULE}:CrashingPolicyPlugin"},
        "lookahead.dynamics": {"exact": f"{MODULE}:ExactPlugin"},
        "lookahead.planners": {"exploding": f"{MODULE}:ExplodingPlannerPlugin"},
    }, {MODULE: SOURCE})

    def label(name: str, kind: str = "simulator") -> str:
        return f"{kind} plugin '{name}' ({DIST} {VERSION})"

    return label
