"""Random damaged sweep definitions (hypothesis), like test_harness_fuzz_inputs.py for the
experiment files: every one is either accepted (a SweepSpec whose cases can be made, exit 0
from the command) or refused with a SweepError message (exit 2, nothing written); never
another exception, never a traceback."""
from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tvh_helpers import built_fmu
from tvharness import cli
from tvharness import sweep as sw
from tvharness.errors import EXIT_BAD_INPUT, EXIT_OK
from tvharness.sweep import spec as sp

EXAMPLES = int(os.environ.get("TV_HARNESS_FUZZ_EXAMPLES", "120"))
DERANDOMIZE = os.environ.get("TV_FUZZ_RANDOM") != "1"
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=DERANDOMIZE,
                suppress_health_check=[HealthCheck.too_slow])

BASE = {
    "sweep": {"duration": 0.5, "comm_step": 0.01, "samples": 2, "seed": 3, "chunk_size": 4},
    "parameters": {"m": {"dist": "normal", "mean": 1.7, "std": 0.1, "min": 1.4, "max": 2.0},
                   "V0": {"dist": "uniform", "low": 0.0, "high": 0.3},
                   "mu_y": [0.45, 0.55], "coupling": True, "solver": [0, 1]},
    "inputs": {"manoeuvres": ["forward", "right_turn"], "pairs": [[1.0, 2.0]], "omega_L": [3.0]},
}
KEYS = ["sweep", "parameters", "inputs", "experiments", "duration", "comm_step", "samples", "seed",
        "chunk_size", "case_timeout", "stepping", "m", "mu_y", "traction_law", "h_max", "omega_L", "omega_R",
        "pairs", "manoeuvres", "files", "dist", "low", "high", "mean", "std", "mu", "median", "sigma", "min",
        "max", "", "nonsense"]
NUMBER = st.one_of(
    st.integers(-3, 20),
    st.sampled_from([0, -1, 2**63, sp.MAX_SAMPLES + 1, sp.MAX_CHUNK + 1, 10**30, 1e-300, -0.0, 1e300, 0.5]),
    st.floats(allow_nan=True, allow_infinity=True, width=64),
)
SCALAR = st.one_of(st.none(), st.booleans(), NUMBER, st.text(max_size=8),
                   st.sampled_from(["forward", "pivot_left", "uniform", "normal", "lognormal", "segments",
                                    "comm_step", "many", "nope.csv"]))
ANY = st.recursive(SCALAR, lambda c: st.lists(c, max_size=4) | st.dictionaries(st.sampled_from(KEYS), c,
                                                                                max_size=4), max_leaves=8)
#: plausible values (numbers, short lists of numbers) half of the time, anything otherwise
VALUE = st.one_of(NUMBER, st.lists(NUMBER, min_size=1, max_size=3), ANY)


@st.composite
def mutated(draw):
    d = json.loads(json.dumps(BASE))
    for _ in range(draw(st.integers(1, 4))):
        node = d
        while True:  # walk to a random table (or list) inside the definition
            subs = [k for k, v in (node.items() if isinstance(node, dict) else enumerate(node))
                    if isinstance(v, (dict, list)) and v]
            if not subs or draw(st.booleans()):
                break
            node = node[draw(st.sampled_from(subs))]
        op = draw(st.sampled_from(["set", "del", "add"]))
        if isinstance(node, list):
            i = draw(st.integers(0, len(node) - 1))
            if op == "del":
                del node[i]
            else:
                node[i] = draw(VALUE)
        elif op == "add" or not node:
            node[draw(st.sampled_from(KEYS))] = draw(VALUE)
        else:
            key = draw(st.sampled_from(sorted(node)))
            if op == "del":
                del node[key]
            else:
                node[key] = draw(VALUE)
    return d


def check_definition(path: Path) -> None:
    fmu = built_fmu()
    try:
        spec = sw.load_spec(path, fmu=fmu)
    except sw.SweepError as e:
        assert str(e), "an empty message"
        accepted = False
    else:
        accepted = True
        n = spec.n_cases()
        assert 1 <= n <= sp.MAX_CASES
        for i in {0, n - 1}:
            c = spec.case(i)
            assert len(c.id) == 16 and all(math.isfinite(float(v)) for _, v in c.params)
    out = path.parent / "out.csv"
    code = cli.main(["sweep", str(path), "--fmu", str(fmu), "--out", str(out), "--workers", "0",
                     "--limit", "0", "--no-progress"])
    # --limit 0 only checks: nothing written either way (issue 20: it wrote a header-only CSV)
    assert code == (EXIT_OK if accepted else EXIT_BAD_INPUT) and not out.exists()
    assert not out.with_name(out.name + ".sweep.json").exists()


def test_random_damage_to_a_json_definition():
    @FUZZ
    @given(mutated())
    def run(d):
        with tempfile.TemporaryDirectory() as tmp:
            p = Path(tmp) / "s.json"
            p.write_text(json.dumps(d))
            check_definition(p)

    run()


TOML = """[sweep]
duration = 0.5
comm_step = 0.01
samples = 2
[parameters]
m = { dist = "normal", mean = 1.7, std = 0.1, min = 1.4, max = 2.0 }
mu_y = [0.45, 0.55]
[inputs]
manoeuvres = ["forward"]
"""


def test_random_text_in_a_toml_definition():
    @settings(max_examples=EXAMPLES // 2, deadline=None, derandomize=DERANDOMIZE,
              suppress_health_check=[HealthCheck.too_slow])
    @given(st.integers(0, len(TOML)), st.text(max_size=40))
    def run(at, text):
        with tempfile.TemporaryDirectory() as tmp:
            p = Path(tmp) / "s.toml"
            p.write_text(TOML[:at] + text + TOML[at:])
            check_definition(p)

    run()
