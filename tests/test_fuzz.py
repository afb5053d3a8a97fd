"""Fuzzing the preset loader and the CLI: random bytes and random nested TOML are a Preset or one
BadInput line with exit code 2, never a traceback, a hang or a file written."""
import re
import datetime
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from tifluid.config import presets
from tifluid.report import compose as report
from tifluid.app.cli import main
from tifluid.core.errors import BadInput

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
KEYS = sorted({f.name for cls in presets.SECTIONS.values() for f in presets.dataclasses.fields(cls)})


def toml_value(value) -> str:
    """An inline TOML value (arrays and inline tables inside one another)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value == math.inf else "-inf" if value == -math.inf
                                                 else repr(value))
    if isinstance(value, int):
        return str(value)
    if isinstance(value, (datetime.date, datetime.time)):
        return value.isoformat()
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(v)}" for k, v in value.items()) + "}"
    return json.dumps(value)


scalars = st.one_of(st.booleans(), st.integers(), st.floats(), st.text(max_size=20), st.datetimes(),
                    st.dates(), st.sampled_from(["auto", "file", "glass", "image", "f64", "gpu", "barnes-hut"]))
names = st.one_of(st.sampled_from(KEYS), st.text(max_size=8))
nested = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(names, inner, max_size=4)), max_leaves=12)
sections = st.dictionaries(st.sampled_from([*presets.SECTIONS, "report", "shared", "extra"]),
                           st.dictionaries(names, nested, max_size=5), max_size=4)
top = st.dictionaries(st.sampled_from(["name", "description", "x"]), nested, max_size=2)


@st.composite
def nested_toml(draw) -> str:
    """A preset-shaped TOML text: sections of known and unknown keys with random nested values."""
    lines = [f"{json.dumps(k)} = {toml_value(v)}" for k, v in draw(top).items()]
    for section, table in draw(sections).items():
        lines.append(f"[{section}]")
        lines += [f"{json.dumps(k)} = {toml_value(v)}" for k, v in table.items()]
    if draw(st.booleans()):  # sometimes very deep
        depth = draw(st.integers(1, 600))
        lines.insert(0, f"deep = {'[' * depth}{']' * depth}")
    return "\n".join(lines) + "\n"


def load_or_bad_input(text_or_bytes, overrides=()):
    """The preset loader on this input: a Preset or None (BadInput); anything else fails the test."""
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "fuzz.toml"
        path.write_bytes(text_or_bytes if isinstance(text_or_bytes, bytes) else text_or_bytes.encode("utf-8", "replace"))
        try:
            return presets.load(path, overrides)
        except BadInput as exc:
            assert "\n" not in str(exc) and str(path) in str(exc) or "--set" in str(exc)
            return None


def cli_exits_2_with_one_line(capsys, data, command="run", overrides=()):
    with tempfile.TemporaryDirectory() as d:
        path, out = Path(d) / "fuzz.toml", Path(d) / "out"
        path.write_bytes(data)
        args = [command, str(path), "--out", str(out), "--quiet"] + [a for o in overrides for a in ("--set", o)]
        code = main(args)
        stdout, stderr = capsys.readouterr()
        assert code == 2, stderr
        # one prefix: "tifluid: error:", or for a bad argument "tifluid run: error:" (argparse's habit)
        assert stdout == "" and stderr.count("\n") == 1 and re.match(r"tifluid( \w+)?: error: ", stderr), stderr
        assert "Traceback" not in stderr and not out.exists()


@FUZZ
@given(st.binary(max_size=2000))
def test_random_bytes_load_or_are_bad_input(data):
    load_or_bad_input(data)


@FUZZ
@given(nested_toml())
def test_random_nested_toml_loads_or_is_bad_input(text):
    load_or_bad_input(text)
    try:
        report.load([str(_write(text))])
    except BadInput as exc:
        assert "\n" not in str(exc)


def _write(text) -> Path:
    path = Path(tempfile.mkdtemp()) / "fuzz.toml"
    path.write_text(text, errors="replace")
    return path


@FUZZ
@given(data=st.binary(max_size=2000))
def test_random_bytes_at_the_cli(data, capsys):
    assume(load_or_bad_input(data) is None)  # a valid preset would start a run
    cli_exits_2_with_one_line(capsys, data)


@FUZZ
@given(text=nested_toml(), command=st.sampled_from(["run", "report"]))
def test_random_nested_toml_at_the_cli(text, command, capsys):
    assume(load_or_bad_input(text) is None)
    if command == "report":
        try:
            report.load([str(_write(text))])
            assume(False)  # a valid report would start
        except BadInput:
            pass
    cli_exits_2_with_one_line(capsys, text.encode("utf-8", "replace"), command)


@FUZZ
@given(overrides=st.lists(st.one_of(
    st.text(max_size=30),
    st.builds(lambda s, k, v: f"{s}.{k}={toml_value(v)}", st.sampled_from([*presets.SECTIONS, "x"]), names, nested)),
    min_size=1, max_size=3))
def test_random_set_values_at_the_cli(overrides, capsys):
    base = b'[output]\nframes = false\nvideo = false\n'
    assume(all("\x00" not in o for o in overrides))  # argv cannot hold NUL
    assume(load_or_bad_input(base, overrides) is None)
    cli_exits_2_with_one_line(capsys, base, "run", overrides)


@settings(max_examples=5, deadline=None)
@given(st.one_of(st.binary(min_size=1, max_size=500), nested_toml().map(lambda t: t.encode("utf-8", "replace"))))
def test_the_console_script_on_fuzzed_files(data):
    assume(load_or_bad_input(data) is None)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "fuzz.toml"
        path.write_bytes(data)
        proc = subprocess.run([sys.executable, "-m", "tifluid", "run", str(path), "--out", str(Path(d) / "out")],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2 and proc.stdout == ""
        assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr
        assert not (Path(d) / "out").exists()
