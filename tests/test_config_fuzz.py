"""No input makes `navbench check` print a traceback: random configs and mutations of the shipped ones."""

import copy
from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from navbench.cli import main

CONFIGS = sorted((Path(__file__).resolve().parents[1] / "configs").glob("*.yaml"))
SHIPPED = [yaml.safe_load(p.read_text()) for p in CONFIGS if "include" not in p.read_text()]

junk = st.one_of(
    st.none(), st.booleans(), st.integers(-10**9, 10**9),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
    st.lists(st.integers(-5, 5), max_size=3), st.dictionaries(st.text(max_size=6), st.integers(), max_size=2),
)
keys = st.sampled_from(["name", "algorithms", "worlds", "seeds", "duration", "dt", "task", "noise", "sensors",
                        "standoff", "outputs", "quick", "mode", "grid", "max_steps", "include", "random",
                        "scenario", "file", "params", "label", "world_seeds", "size", "clutter", "bogus"])
documents = st.recursive(junk, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(keys, inner, max_size=5)), max_leaves=12)


def paths(doc, prefix=()):
    """Every (path, value) inside a nested config."""
    yield prefix, doc
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from paths(v, prefix + (i,))


@st.composite
def mutations(draw):
    doc = copy.deepcopy(draw(st.sampled_from(SHIPPED)))
    for _ in range(draw(st.integers(1, 3))):
        places = [p for p, _ in paths(doc) if p]
        if not places:
            break
        where = draw(st.sampled_from(places))
        parent = doc
        for step in where[:-1]:
            parent = parent[step]
        action = draw(st.sampled_from(["replace", "delete", "rename"]))
        if action == "replace":
            parent[where[-1]] = draw(junk)
        elif action == "delete":
            del parent[where[-1]]
        elif isinstance(parent, dict):
            parent[draw(keys)] = parent.pop(where[-1])
    return doc


def check_does_not_crash(doc, tmp_path, capsys):
    path = tmp_path / "fuzz.yaml"
    path.write_text(yaml.safe_dump(doc) if not isinstance(doc, str) else doc)
    code = main(["check", str(path), "--quick"])
    out, err = capsys.readouterr()
    assert code in (0, 2), (code, err)
    assert "Traceback" not in err
    if code == 2:
        assert len(err.strip().splitlines()) == 1 and err.startswith("navbench: error: "), err


FUZZ = settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                        HealthCheck.too_slow])


@FUZZ
@given(doc=documents)
def test_random_configs_never_crash(doc, tmp_path, capsys):
    check_does_not_crash(doc, tmp_path, capsys)


@FUZZ
@given(doc=mutations())
def test_mutated_shipped_configs_never_crash(doc, tmp_path, capsys):
    check_does_not_crash(doc, tmp_path, capsys)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=st.text(max_size=80))
def test_arbitrary_text_never_crashes(text, tmp_path, capsys):
    check_does_not_crash(text, tmp_path, capsys)
