"""Unit tests of the sweep machinery that need no FMU: definitions and their limits, case
generation, distributions, case ids (stable across versions), output files, resume and
the one-row-per-case rule."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tvharness import sweep as sw
from tvharness.commands import sweep as sweep_command
from tvharness.sweep import spec as sp

REPO = Path(__file__).resolve().parents[2]
#: the FMU's outputs, for rows made up without an FMU
OUTPUTS = ("X", "Y", "psi", "vx", "vy", "yaw_rate", "ax", "ay", "slip_L", "slip_R", "F_TL", "F_TR", "d_s")


def spec_of(text: str, tmp_path=None) -> sw.SweepSpec:
    import tomllib

    return sw.parse_spec(tomllib.loads(text), base_dir=tmp_path or ".")


# --- definitions and case generation ---------------------------------------


def test_grid_is_the_cartesian_product_of_parameters_and_inputs():
    spec = spec_of(
        """
        [parameters]
        mu_y = [0.4, 0.55, 0.7]
        solver = [0, 1]
        m = 1.8
        [inputs]
        manoeuvres = ["forward", "right_turn"]
        """
    )
    cases = spec.cases()
    assert len(cases) == spec.n_cases() == 3 * 2 * 2
    combos = {(dict(c.params)["mu_y"], dict(c.params)["solver"], c.manoeuvre) for c in cases}
    assert len(combos) == 12
    assert all(dict(c.params)["m"] == 1.8 for c in cases)
    rt = [c for c in cases if c.manoeuvre == "right_turn"]
    assert {(c.omega_L, c.omega_R) for c in rt} == {(4.0, 2.0)}
    # lazily: case(i) is the i-th of the list, iter_cases the same sequence
    assert [spec.case(i) for i in range(len(cases))] == cases == list(spec.iter_cases())
    with pytest.raises(IndexError):
        spec.case(len(cases))


def test_constant_inputs_grid_and_pairs():
    spec = spec_of(
        """
        [inputs]
        omega_L = [1.0, 2.0]
        omega_R = [3.0, 4.0, 5.0]
        pairs = [[-2.0, 2.0]]
        """
    )
    got = sorted((c.omega_L, c.omega_R) for c in spec.cases())
    assert got == sorted([(a, b) for a in (1.0, 2.0) for b in (3.0, 4.0, 5.0)] + [(-2.0, 2.0)])


def test_manoeuvre_names_come_from_the_one_table():
    from tvharness.manoeuvres import MANOEUVRES, PAPER_MANOEUVRES

    spec = spec_of('[inputs]\nmanoeuvres = ["forward", "right", "right_turn", "left_turn", "pivot_left"]')
    got = {c.manoeuvre: (c.omega_L, c.omega_R) for c in spec.cases()}
    # right and right_turn are the same inputs: the same case, run once (the first name kept)
    assert got == {"forward": MANOEUVRES["forward"], "right": MANOEUVRES["right"],
                   "left_turn": MANOEUVRES["left"], "pivot_left": MANOEUVRES["pivot_left"]}
    assert [n for n, *_ in PAPER_MANOEUVRES] == ["forward", "right", "left"]


def test_duration_and_comm_step_reach_the_cases():
    spec = spec_of("[sweep]\nduration = 2.0\ncomm_step = 0.001\n")
    [c] = spec.cases()
    assert (c.duration, c.comm_step) == (2.0, 0.001)
    with pytest.raises(sw.SweepError, match="whole number"):
        spec_of("[sweep]\nduration = 1.0\ncomm_step = 0.3\n")


def test_monte_carlo_is_deterministic_for_a_seed_and_crossed_with_the_grid():
    text = """
        [sweep]
        samples = 50
        seed = {seed}
        [parameters]
        m = {{ dist = "normal", mean = 1.7, std = 0.2, min = 1.4, max = 2.0 }}
        mu_y = {{ dist = "uniform", low = 0.4, high = 0.7 }}
        solver = [0, 1]
        """
    a = spec_of(text.format(seed=7)).cases()
    b = spec_of(text.format(seed=7)).cases()
    c = spec_of(text.format(seed=8)).cases()
    assert len(a) == 100
    assert [x.params for x in a] == [x.params for x in b]
    assert [x.id for x in a] == [x.id for x in b]
    assert {dict(x.params)["m"] for x in a} != {dict(x.params)["m"] for x in c}
    # the same 50 draws are used at each grid point (common random numbers)
    s0 = sorted(dict(x.params)["m"] for x in a if dict(x.params)["solver"] == 0)
    s1 = sorted(dict(x.params)["m"] for x in a if dict(x.params)["solver"] == 1)
    assert s0 == s1 and len(set(s0)) == 50
    assert all(1.4 <= dict(x.params)["m"] <= 2.0 for x in a)
    assert all(0.4 <= dict(x.params)["mu_y"] < 0.7 for x in a)
    assert all(type(dict(x.params)["m"]) is float for x in a)


@pytest.mark.parametrize(
    "dist, mean, lo, hi",
    [
        ({"dist": "uniform", "low": 2.0, "high": 4.0}, 3.0, 2.0, 4.0),
        ({"dist": "normal", "mean": 1.0, "std": 0.5}, 1.0, -math.inf, math.inf),
        # lognormal(mu, sigma) has mean exp(mu + sigma^2/2)
        ({"dist": "lognormal", "mu": 0.0, "sigma": 0.25}, math.exp(0.25**2 / 2), 0.0, math.inf),
        ({"dist": "lognormal", "median": 2.0, "sigma": 0.1}, 2.0 * math.exp(0.005), 0.0, math.inf),
    ],
)
def test_distributions_have_their_mean_and_support(dist, mean, lo, hi):
    x = sw.sample_distribution(sp._check_dist("p", dict(dist)), 40_000, np.random.default_rng(3))
    assert x.shape == (40_000,)
    assert np.all((x >= lo) & (x <= hi))
    assert abs(x.mean() - mean) < 0.01 * max(1.0, abs(mean))


def test_truncated_normal_is_truncated_not_clipped():
    d = sp._check_dist("p", {"dist": "normal", "mean": 0.0, "std": 1.0, "min": -0.5, "max": 1.0})
    x = sw.sample_distribution(d, 20_000, np.random.default_rng(0))
    assert x.min() >= -0.5 and x.max() <= 1.0
    # clipping would pile up mass exactly at the bounds
    assert np.count_nonzero(x == -0.5) + np.count_nonzero(x == 1.0) == 0
    # mean of N(0,1) truncated to [-0.5, 1]: (pdf(-0.5) - pdf(1)) / (cdf(1) - cdf(-0.5))
    pdf = lambda z: math.exp(-z * z / 2) / math.sqrt(2 * math.pi)  # noqa: E731
    cdf = lambda z: 0.5 * (1 + math.erf(z / math.sqrt(2)))  # noqa: E731
    expect = (pdf(-0.5) - pdf(1.0)) / (cdf(1.0) - cdf(-0.5))
    assert abs(x.mean() - expect) < 0.01


@pytest.mark.parametrize(
    "bad, words",
    [
        ('[parameters]\nm = { dist = "gamma", k = 1 }', "unknown keys"),
        ('[parameters]\nm = { dist = "gamma" }', "must be one of"),
        ('[parameters]\nm = { dist = "normal", mean = 1 }', "needs 'mean' and 'std'"),
        ('[parameters]\nm = { dist = "uniform", low = 2, high = 1 }', "low < high"),
        ('[parameters]\nm = { dist = "normal", mean = 1, std = 1, min = 3, max = 2 }', "min < max"),
        ('[parameters]\nm = { dist = "normal", mean = 1, std = nan }', "finite"),
        ('[parameters]\nm = { dist = "normal", mean = 0, std = 1, min = 40, max = 41 }', "mass"),
        ('[parameters]\nm = { dist = "lognormal", mu = 0, median = 1, sigma = 1 }', "one of them"),
        ('[parameters]\nm = { dist = "uniform", low = 0, high = 1, std = 1 }', "do not belong"),
        ("[parameters]\nm = []", "empty grid"),
        ('[parameters]\nm = ["a"]', "finite numbers or booleans"),
        ("[parameters]\nm = [1, inf]", "finite numbers"),
        ("[parameters]\nm = nan", "finite"),
        ('[parameters]\nm = "heavy"', "a number, a boolean, a list"),
        ("[parameters]\nomega_L = [1, 2]", "not a parameter"),
        ('[inputs]\nmanoeuvres = ["moonwalk"]', "unknown manoeuvre"),
        ("[inputs]\nmanoeuvres = [3]", "unknown manoeuvre"),
        ("[inputs]\nomega_L = [nan]", "finite"),
        ("[inputs]\nomega_L = []", "empty"),
        ("[inputs]\npairs = [[1, 2, 3]]", "pairs"),
        ("[inputs]\npairs = 3", "pairs"),
        ("[inputs]\nomega_l = 3", "unknown keys"),
        ("[sweep]\nsamples = 0", "samples"),
        ('[sweep]\nsamples = "many"', "samples must be an integer"),
        ("[sweep]\nsamples = 1.5", "samples must be an integer"),
        ("[sweep]\nsamples = true", "samples must be an integer"),
        (f"[sweep]\nsamples = {sp.MAX_SAMPLES + 1}", "samples"),
        ("[sweep]\nseed = -1", "seed"),
        ("[sweep]\nduration = inf", "duration must be a finite number"),
        ("[sweep]\nduration = -1", "duration must be > 0"),
        ("[sweep]\nduration = 1e9", "more than"),
        ("[sweep]\ncomm_step = inf", "comm_step must be a finite number"),
        ("[sweep]\ncomm_step = 0", "comm_step must be > 0"),
        ("[sweep]\ncomm_step = 1e-12", "steps, more than"),
        ("[sweep]\ncomm_step = 20.0", "whole number"),
        ("[sweep]\nchunk_size = 0", "chunk_size"),
        ("[sweep]\nchunk_size = -5", "chunk_size"),
        ("[sweep]\ncase_timeout = 0", "case_timeout"),
        ('[sweep]\nstepping = "fast"', "stepping"),
        ("[sweep]\nworkers = 3", "unknown keys"),
        ("sweep = 3", "must be a table"),
        ("[paramters]\nm = 1", "unknown sections"),
        ("[experiments]\nfiles = []", "needs files"),
        ("[experiments]\nfiles = [3]", "file names"),
        ('[experiments]\nfiles = ["none.csv"]', "not found"),
        ('[experiments]\nfile = ["none.csv"]', "unknown keys"),
    ],
)
def test_bad_definitions_are_refused_with_a_message(bad, words):
    with pytest.raises(sw.SweepError) as e:
        spec_of(bad)
    assert words in str(e.value)


def test_a_case_space_too_big_to_run_is_refused_before_any_case_is_made():
    grid = ", ".join(str(1.0 + i / 1000) for i in range(1000))
    text = "\n".join(f"{p} = [{grid}]" for p in ("m", "mu_y", "mu_x", "k"))
    with pytest.raises(sw.SweepError, match="more than"):
        spec_of("[parameters]\n" + text)


def test_three_million_samples_are_made_lazily():
    """Issue 8: `--limit 1` on a 3-million-sample definition took 94 s and 2 GB (a list of
    every case). Now only the draws are made: 3e6 x 2 floats, any case is one index away."""
    spec = spec_of('[sweep]\nsamples = 3000000\n[parameters]\nm = { dist = "uniform", low = 1.5, high = 2.0 }\n'
                   'V0 = { dist = "normal", mean = 0.2, std = 0.01 }\n[inputs]\nmanoeuvres = ["forward", "left"]')
    assert spec.n_cases() == 6_000_000
    last = spec.case(6_000_000 - 1)
    assert last.manoeuvre == "left" and 1.5 <= dict(last.params)["m"] <= 2.0
    first = list(zip(range(3), spec.iter_cases()))
    assert [c.manoeuvre for _, c in first] == ["forward", "left", "forward"]


def test_json_and_toml_definitions_are_the_same(tmp_path):
    data = {"sweep": {"samples": 4, "seed": 2},
            "parameters": {"m": {"dist": "uniform", "low": 1.5, "high": 1.9}, "mu_y": [0.5, 0.6]},
            "inputs": {"manoeuvres": ["left_turn"]}}
    (tmp_path / "s.json").write_text(json.dumps(data))
    (tmp_path / "s.toml").write_text(
        '[sweep]\nsamples = 4\nseed = 2\n[parameters]\nm = { dist = "uniform", low = 1.5, high = 1.9 }\n'
        'mu_y = [0.5, 0.6]\n[inputs]\nmanoeuvres = ["left_turn"]\n'
    )
    a = [c.id for c in sw.load_spec(tmp_path / "s.json").cases()]
    b = [c.id for c in sw.load_spec(tmp_path / "s.toml").cases()]
    assert a == b and len(a) == 8


@pytest.mark.parametrize("name, text, words", [
    # the words of tvharness.textio, which reads every definition and metadata file
    ("bad.toml", "[sweep\nsamples = 3", "invalid TOML"),
    ("dup.toml", "[sweep]\nsamples = 3\nsamples = 4\n", "invalid TOML"),
    ("bad.json", '{"sweep": {"samples": 3,}}', "invalid JSON"),
    ("dup.json", '{"sweep": {"samples": 3, "samples": 4}}', "duplicate key 'samples'"),
    ("list.json", "[1, 2]", "must be a JSON object"),
    ("latin1.toml", b"[sweep]\n# caf\xe9\n", "not UTF-8 text"),
])
def test_unreadable_definition_files_are_messages(tmp_path, name, text, words):
    p = tmp_path / name
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(sw.SweepError) as e:
        sw.load_spec(p)
    assert words in str(e.value) and name in str(e.value)
    with pytest.raises(sw.SweepError, match="not found"):
        sw.load_spec(tmp_path / "missing.toml")


def test_overrides_are_checked_like_the_file():
    with pytest.raises(sw.SweepError, match="samples"):
        sw.load_spec(REPO / "sweeps" / "monte_carlo.toml", samples=0)
    assert sw.load_spec(REPO / "sweeps" / "monte_carlo.toml", samples=3).n_cases() == 6


# --- case ids --------------------------------------------------------------


def test_case_id_is_a_function_of_the_case_content():
    c = sw.Case((("m", 1.7), ("mu_y", 0.55)), 4.0, 2.0)
    assert c.id == sw.Case((("m", 1.7), ("mu_y", 0.55)), 4.0, 2.0).id
    assert len(c.id) == 16 and int(c.id, 16) >= 0
    others = [
        sw.Case((("m", 1.7000000000000002), ("mu_y", 0.55)), 4.0, 2.0),  # one ulp
        sw.Case((("m", 1.7), ("mu_y", 0.55)), 2.0, 4.0),
        sw.Case((("m", 1.7), ("mu_y", 0.55)), 4.0, 2.0, duration=5.0),
        sw.Case((("m", 1.7), ("mu_y", 0.55)), 4.0, 2.0, comm_step=0.001),
        sw.Case((("m", 1.7),), 4.0, 2.0),
    ]
    assert len({c.id} | {o.id for o in others}) == 6
    # the manoeuvre's name is a label: the same inputs are the same case
    assert sw.Case((), 4.0, 4.0, manoeuvre="forward").id == sw.Case((), 4.0, 4.0).id


def _id_by_definition(c: sw.Case) -> str:
    """The id as docs/sweep.md defines it (and the first version computed it)."""
    key = {"params": [[k, sp._canon(v)] for k, v in c.params],
           "omega": [sp._canon(c.omega_L), sp._canon(c.omega_R)], "experiment": c.experiment_digest,
           "duration": sp._canon(c.duration), "comm_step": sp._canon(c.comm_step)}
    return hashlib.sha256(json.dumps(key, sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:16]


VALUE = st.one_of(st.floats(allow_nan=False), st.integers(-2**70, 2**70), st.booleans())


@settings(max_examples=200, deadline=None, derandomize=True)
@given(params=st.dictionaries(st.text(min_size=1, max_size=6), VALUE, max_size=5),
       wl=st.one_of(st.none(), st.floats(allow_nan=False)), dur=st.floats(0.001, 1e6),
       step=st.one_of(st.none(), st.floats(1e-6, 1.0)), digest=st.one_of(st.none(), st.text(max_size=16)))
def test_fast_case_id_equals_the_json_definition(params, wl, dur, step, digest):
    c = sw.Case(tuple(sorted(params.items())), wl, 2.0, experiment_digest=digest, duration=dur, comm_step=step)
    assert c.id == _id_by_definition(c)


def make_id_experiments(d: Path) -> None:
    """Fixed experiment files whose case ids are pinned below: a plain CSV, and the
    harness's format with held and with linearly interpolated inputs."""
    d.mkdir(parents=True, exist_ok=True)
    t_pose = [round(0.1 * k, 10) for k in range(21)]
    rows = ["time,omega_L,omega_R,X,Y,psi"] + [
        f"{t!r},{4.0 if t < 1 else 1.0},{2.0 if t < 1 else 3.0},{0.05 * t!r},{-0.01 * t * t!r},{-0.2 * t!r}"
        for t in t_pose]
    (d / "plain.csv").write_text("\n".join(rows) + "\n")
    (d / "in.csv").write_text("t,wl,wr\n0.0,4.0,4.0\n0.5,4.0,2.0\n1.25,1.0,3.0\n2.0,1.0,3.0\n")
    (d / "pose.csv").write_text("t,x,y,yaw\n" + "".join(f"{t!r},{0.09 * t!r},{0.01 * t!r},{0.05 * t!r}\n"
                                                        for t in t_pose))
    for name, interp in (("held", "previous"), ("ramp", "linear")):
        meta = {
            "format": "tvharness-experiment/1", "name": name, "manoeuvre": "zigzag",
            "vehicle": {"parameters": {"m": 1.8}},
            "provenance": {"kind": "synthetic", "recorded_by": "test_sweep", "licence": "CC0-1.0"},
            "files": {"in": {"path": "in.csv", "units": {"t": "s", "wl": "rad/s", "wr": "rad/s"}},
                      "pose": {"path": "pose.csv", "units": {"t": "s", "x": "m", "y": "m", "yaw": "rad"}}},
            "inputs": {"file": "in", "time": "t", "left": "wl", "right": "wr", "interpolation": interp},
            "pose": {"file": "pose", "time": "t", "X": "x", "Y": "y", "psi": "yaw"},
            "acceptance": {"gate": False},
        }
        (d / f"{name}.json").write_text(json.dumps(meta))


def test_case_ids_are_the_same_as_in_the_first_version(tmp_path):
    """Ids computed by the sweep before it became a package (commit 9079c6a): a resumed
    output keeps its rows. The one documented change: an experiment with linear
    interpolation whose pose times fall within 1 ns of the 10-ms grid (the old sweep kept
    both points, a 5e-17-s step; it now plans the run as validate does)."""
    first = {"grid.toml": ("c486211f985983db", "9563c6ff002b4ffd", "5be07179066d80d8", 54),
             "monte_carlo.toml": ("a0963a068cd031bf", "9bcacd819bb9e9b8", "349c2d3fe5fa5038", 1000),
             "inputs.toml": ("976bd0b60b5b543e", "6ac47e3d732f52a4", "627a68d4d627b3ed", 27)}
    for name, (a, b, last, n) in first.items():
        cases = sw.load_spec(REPO / "sweeps" / name).cases()
        assert (cases[0].id, cases[1].id, cases[-1].id, len(cases)) == (a, b, last, n), name
    make_id_experiments(tmp_path)
    spec = sw.parse_spec({"parameters": {"mu_y": [0.5, 0.6]},
                          "experiments": {"files": ["plain.csv", "held.json", "ramp.json"]}}, base_dir=tmp_path)
    got = {(c.experiment, dict(c.params)["mu_y"]): c.id for c in spec.cases()}
    assert got[("plain", 0.5)] == "0846a65006af931c" and got[("plain", 0.6)] == "f649fc46495d0f9c"
    assert got[("held", 0.5)] == "9834dd55fd98d597" and got[("held", 0.6)] == "e9a91dcd7c75b513"
    assert got[("ramp", 0.5)] == "edfbf2e12207d8ec"  # was f3cada64aef42f20, see the docstring
    ramp = spec.experiment("ramp")
    assert min(np.diff(ramp.plan.t)) > 1e-9  # no sub-ns steps any more


def test_duplicate_cases_are_run_once():
    spec = spec_of('[parameters]\nm = [1.7, 1.7, 1.8]\n[inputs]\nmanoeuvres = ["forward"]\npairs = [[4.0, 4.0]]')
    assert len(spec.cases()) == 2 == spec.n_cases()
    # 1 and 1.0 are different values (an int and a float): two cases, as before
    assert spec_of("[parameters]\nm = [1, 1.0]").n_cases() == 2


# --- output files and resume -----------------------------------------------


def fake_rows(cases, fail=(), salt=0):
    rows = []
    for i, c in enumerate(cases):
        r = c.columns()
        r.update({o: math.sin(i + k + salt) / 3 for k, o in enumerate(OUTPUTS)})
        r["status"] = "error: boom" if c.id in fail else "ok"
        rows.append(r)
    return rows


SPEC = """
[sweep]
samples = 6
[parameters]
m = { dist = "normal", mean = 1.7, std = 0.1 }
solver = [0, 1]
coupling = [true, false]
[inputs]
manoeuvres = ["forward", "pivot_left"]
"""


def writer(out, spec, resume=False, **kw):
    return sw.RowWriter(out, spec.columns(OUTPUTS), resume=resume, types=spec.column_types(OUTPUTS),
                        flush_s=0.0, **kw)


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_rows_round_trip_exactly(tmp_path, suffix):
    spec = spec_of(SPEC)
    cases = spec.cases()
    rows = fake_rows(cases)
    out = tmp_path / f"r{suffix}"
    w = writer(out, spec)
    w.write(rows[:10])
    w.write(rows[10:])
    w.close(complete=True)
    got = sw.read_results(out)
    want = sorted(({c: r.get(c) for c in spec.columns(OUTPUTS)} for r in rows), key=lambda r: r["case_id"])
    assert got == want  # floats bit for bit, ints, bools, None
    assert not (tmp_path / f"r{suffix}.parts").exists()


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_existing_output_needs_resume(tmp_path, suffix):
    spec = spec_of(SPEC)
    out = tmp_path / f"r{suffix}"
    w = writer(out, spec)
    w.write(fake_rows(spec.cases()[:3]))
    w.close(complete=False)
    with pytest.raises(sw.SweepError, match="resume"):
        writer(out, spec)
    other = spec.columns(OUTPUTS)[:-1] + ["extra", "status"]
    with pytest.raises(sw.SweepError, match="columns"):
        sw.RowWriter(out, other, resume=True)


@pytest.mark.parametrize("bad", ["r.txt", "folder.csv"])
def test_unusable_outputs_are_messages(tmp_path, bad):
    (tmp_path / "folder.csv").mkdir()
    with pytest.raises(sw.SweepError):
        writer(tmp_path / bad, spec_of(SPEC))


def test_csv_resume_drops_a_torn_last_line_and_failed_cases(tmp_path):
    spec = spec_of(SPEC)
    cases = spec.cases()
    out = tmp_path / "r.csv"
    w = writer(out, spec)
    w.write(fake_rows(cases[:8], fail={cases[2].id}))
    w.close(complete=False)
    # a kill in the middle of a write leaves half a line
    with open(out, "a") as f:
        f.write(cases[8].id + ",1.7,0,True,forw")
    w = writer(out, spec, resume=True)
    assert w.done == {c.id for c in cases[:8]} - {cases[2].id}
    assert w.failed == {cases[2].id}
    w.write(fake_rows(cases[8:10]))
    w.close(complete=False)
    got = sw.read_results(out)
    assert len(got) == 10
    assert {r["case_id"] for r in got} == {c.id for c in cases[:10]}


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_a_retried_case_replaces_its_failed_row_after_any_number_of_resumes(tmp_path, suffix):
    """Issue 8: one case had 3 rows after three resumes. A retry replaces the failed row,
    whether it fails again or not, also when the run is killed before it closes."""
    spec = spec_of(SPEC)
    cases = spec.cases()[:6]
    bad = {cases[1].id, cases[4].id}
    out = tmp_path / f"r{suffix}"

    def lines() -> int:
        if suffix == ".csv":
            return out.read_text().count("\n") - 1
        import pyarrow.parquet as pq
        return pq.read_table(out).num_rows

    w = writer(out, spec)
    w.write(fake_rows(cases, fail=bad))
    w.close(complete=True)
    for salt in (1, 2):  # two resumes in which the two cases fail again
        w = writer(out, spec, resume=True)
        assert w.failed == bad
        w.write(fake_rows([c for c in cases if c.id in bad], fail=bad, salt=salt))
        w.close(complete=True)
        assert lines() == 6
    # a resume killed after writing the retries (no close): two rows on disk for a moment ...
    w = writer(out, spec, resume=True)
    w.write(fake_rows([c for c in cases if c.id in bad], salt=3))
    if suffix == ".csv":
        w._f.close()
        assert lines() == 8
    # ... read as one row per case, and cleaned up when the output is next opened
    got = sw.read_results(out if suffix == ".csv" else out)
    w2 = writer(out, spec, resume=True)
    assert w2.failed == set() and w2.done == {c.id for c in cases}
    w2.close(complete=True)
    assert lines() == 6
    got = sw.read_results(out)
    assert len(got) == 6 and all(r["status"] == "ok" for r in got)


def test_parquet_resume_keeps_parts_and_drops_a_torn_part(tmp_path):
    spec = spec_of(SPEC)
    cases = spec.cases()
    out = tmp_path / "r.parquet"
    w = writer(out, spec)
    w.write(fake_rows(cases[:5]))
    w.write(fake_rows(cases[5:9]))
    # as after a kill: no close(); plus a part file cut short
    parts = tmp_path / "r.parquet.parts"
    good = sorted(parts.glob("part-*.parquet"))
    assert len(good) == 2
    (parts / "part-000002.parquet").write_bytes(good[0].read_bytes()[:100])
    (parts / "part-000003.tmp").write_bytes(b"junk")
    w = writer(out, spec, resume=True)
    assert w.done == {c.id for c in cases[:9]}
    w.write(fake_rows(cases[9:12]))
    w.close(complete=False)
    assert {r["case_id"] for r in sw.read_results(out)} == {c.id for c in cases[:12]}
    # a resumed run that finishes keeps every row and removes the parts
    w = writer(out, spec, resume=True)
    assert len(w.done) == 12
    w.write(fake_rows(cases[12:]))
    w.close(complete=True)
    assert not parts.exists()
    got = sw.read_results(out)
    assert [r["case_id"] for r in got] == sorted(c.id for c in cases)


def test_parquet_rows_are_collected_between_flushes(tmp_path):
    spec = spec_of(SPEC)
    cases = spec.cases()
    out = tmp_path / "r.parquet"
    w = sw.RowWriter(out, spec.columns(OUTPUTS), resume=False, types=spec.column_types(OUTPUTS), flush_s=3600)
    for c in cases:
        w.write(fake_rows([c]))
    assert not list((tmp_path / "r.parquet.parts").glob("part-*"))  # nothing written yet
    w.close(complete=True)
    assert len(sw.read_results(out)) == len(cases)


def test_csv_cells_with_commas_quotes_and_newlines(tmp_path):
    spec = spec_of("[parameters]\nm = 1.7")
    [c] = spec.cases()
    row = fake_rows([c])[0]
    row["status"] = 'error: FmuError: bad, "very" bad\nsecond line'
    out = tmp_path / "r.csv"
    w = writer(out, spec)
    w.write([row])
    w.close(complete=True)
    [got] = sw.read_results(out)
    assert got["status"] == 'error: FmuError: bad, "very" bad | second line'
    assert out.read_text().count("\n") == 2  # one line per row: a torn line can be cut


# --- experiments -------------------------------------------------------------


def test_experiment_files_define_cases(tmp_path):
    t = np.arange(0, 1.0001, 0.1)
    for name, w in (("e1", 4.0), ("e2", 2.0)):
        lines = ["time,omega_L,omega_R,X,Y"] + [f"{float(x)!r},{w},{w},{0.1 * float(x)!r},0.0" for x in t]
        (tmp_path / f"{name}.csv").write_text("\n".join(lines) + "\n")
    spec = spec_of('[parameters]\nmu_y = [0.5, 0.6]\n[experiments]\nfiles = ["e1.csv", "e2.csv"]', tmp_path)
    cases = spec.cases()
    assert len(cases) == 4
    assert {c.experiment for c in cases} == {"e1", "e2"}
    assert all(c.duration == pytest.approx(1.0) and c.comm_step is None for c in cases)
    assert "rmse_pos" in spec.columns(OUTPUTS)
    # the harness's one experiment type
    from tvharness.experiment import Experiment

    e = sw.load_experiment(tmp_path / "e1.csv")
    assert isinstance(e, Experiment)
    assert "psi" not in e.pose.values and e.inputs.t.size == 11 and e.pose.values["X"][-1] == pytest.approx(0.1)
    assert all(isinstance(x.experiment, Experiment) for x in spec.experiments)
    with pytest.raises(sw.SweepError, match="drop \\[inputs\\]"):
        spec_of('[inputs]\nomega_L = 1\n[experiments]\nfiles = ["e1.csv"]', tmp_path)


@pytest.mark.parametrize("text, words", [
    ("time,omega_L,X,Y\n0,1,0,0\n1,1,0,0\n", "omega_R"),
    ("time,omega_L,omega_R,X,Y\n0,1,1,0,0\n", "at least two"),
    ("time,omega_L,omega_R,X,Y\n0,1,1,0,0\n1,1,1,0\n", ":3: 4 cells"),
    ("time,omega_L,omega_R,X,Y\n0,1,1,0,0\n1,1,4_0,0,0\n", ":3:3: '4_0' is not a finite number"),
    ("time,omega_L,omega_R,X,Y\n0,1,1,0,0\n1,1,nan,0,0\n", "not a finite number"),
    ("time,omega_L,omega_R,X,Y\n0,1,1,0,0\n0,1,1,0,0\n", ":3: time must be strictly increasing"),
    ("", "empty"),
])
def test_bad_plain_csv_experiments_are_messages(tmp_path, text, words):
    (tmp_path / "bad.csv").write_text(text)
    with pytest.raises(sw.SweepError) as e:
        sw.load_experiment(tmp_path / "bad.csv")
    assert words in str(e.value) and "bad.csv" in str(e.value)


def test_add_parser_registers_the_subcommand():
    import argparse

    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="cmd")
    sweep_command.add_parser(sub)
    ns = ap.parse_args(["sweep", "s.toml", "--out", "o.parquet", "--workers", "2",
                        "--scheduler", "tcp://127.0.0.1:8786", "--resume"])
    assert ns.func is sweep_command.main
    assert (ns.spec, ns.out, ns.workers, ns.scheduler, ns.resume) == (
        "s.toml", "o.parquet", 2, "tcp://127.0.0.1:8786", True)


@pytest.mark.parametrize("name, n", [("grid.toml", 54), ("monte_carlo.toml", 1000),
                                     ("throughput_10k.toml", 10000), ("inputs.toml", 27)])
def test_example_sweep_files(name, n):
    spec = sw.load_spec(REPO / "sweeps" / name)
    assert spec.n_cases() == n
    assert len({c.id for c in spec.iter_cases()}) == n


def test_parquet_schema_comes_from_the_definition_not_the_rows(tmp_path):
    """A grid [1, 1.5] gives int-looking rows in one part and floats in another: one schema."""
    spec = spec_of("[parameters]\nm = [1, 1.5]\nsolver = [0, 1]\ncoupling = [true, false]")
    types = spec.column_types(OUTPUTS)
    assert (types["m"], types["solver"], types["coupling"], types["X"], types["case_id"]) == (
        "float", "int", "bool", "float", "str")
    cases = spec.cases()
    out = tmp_path / "r.parquet"
    w = writer(out, spec)
    for c in cases:  # one part per row: m == 1 alone in some parts
        w.write(fake_rows([c]))
    w.close(complete=True)
    got = sw.read_results(out)
    assert len(got) == 8
    assert {type(r["m"]) for r in got} == {float} and {type(r["solver"]) for r in got} == {int}
