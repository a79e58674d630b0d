"""Property tests of the other inputs: YAML config files, command-line arguments, output paths.

Each case runs ``yoyo`` in process and must end with exit code 0, or with exit code 2 and
exactly one line on stderr (no traceback), leaving nothing half-written behind. The tests may
run as root, where file modes do not stop writes: unwritable places are a path under a regular
file, ``/proc`` (no new files) and ``/dev/full`` (every write fails with ENOSPC).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import stat
import string
import subprocess
import sys
import tempfile
from pathlib import Path
from unittest import mock

import pytest
import yaml
from conftest import examples, fuzz_case
from hypothesis import given, settings
from hypothesis import strategies as st

from yoyo import files
from yoyo.config import SECTIONS, load_config
from yoyo.tools.cli import main as cli
from yoyo.tools.cli.main import SUBCOMMANDS, main

ROOT = Path(__file__).resolve().parents[2]


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def assert_ok_or_one_line(code, err, must_name=None):
    if code == 0:
        return
    assert code == 2, (code, err)
    assert err.startswith("yoyo: error: ") and err.count("\n") == 1, repr(err)
    assert "Traceback" not in err
    if must_name is not None:
        assert must_name in err, err


def assert_dev_full_intact():
    """/dev/full must still be the device (an atomic rename over it would replace it)."""
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)


@contextlib.contextmanager
def scratch_dir():
    d = Path(tempfile.mkdtemp(prefix="yoyo-fuzz-"))
    try:
        yield d
    finally:
        shutil.rmtree(d, ignore_errors=True)


# -- YAML config files ----------------------------------------------------------------------------

FIELD_NAMES = sorted({f for cls in SECTIONS.values() for f in cls.__dataclass_fields__})
KEYS = st.sampled_from(list(SECTIONS) + FIELD_NAMES) | st.text(max_size=8) | st.integers() | st.none()
SCALARS = (st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=20)
           | st.sampled_from(["thick", "full", "timing", "push", ".nan", "1e-5"]))
DOCS = st.recursive(SCALARS, lambda kids: st.lists(kids, max_size=4)
                    | st.dictionaries(KEYS, kids, max_size=5), max_leaves=20)


@settings(max_examples=examples(200))
@given(doc=DOCS)
def test_any_yaml_document(doc):
    fuzz_case()
    with scratch_dir() as d:
        f = d / "c.yaml"
        f.write_text(yaml.safe_dump(doc, allow_unicode=True))
        code, _, err = _run(["config", "--config", str(f)])
    assert_ok_or_one_line(code, err)


@settings(max_examples=examples(200))
@given(raw=st.binary(max_size=300) | st.text(max_size=200).map(lambda s: s.encode("utf-8"))
       | st.sampled_from([b"yoyo:\n  m: 0.05\n", b"\xef\xbb\xbfyoyo:\n  m: 0.05\n", b"\x00\x01",
                          "yoyo:\n  m: 0.05 # é\n".encode("latin-1"), b"\xff\xfey\x00o\x00"]))
def test_any_bytes_as_config_file(raw):
    """A binary file, invalid UTF-8, NUL bytes, a byte-order mark: loads or one line."""
    fuzz_case()
    with scratch_dir() as d:
        f = d / "c.yaml"
        f.write_bytes(raw)
        code, _, err = _run(["config", "--config", str(f)])
    assert_ok_or_one_line(code, err)      # (names the file, or the key the file got wrong)


def _config_error(tmp_path, text: str | bytes) -> str:
    f = tmp_path / "c.yaml"
    (f.write_bytes if isinstance(text, bytes) else f.write_text)(text)
    code, _, err = _run(["config", "--config", str(f)])
    assert code == 2 and err.count("\n") == 1, err
    return err


@pytest.mark.parametrize("text, match", [
    ("- 1\n- 2\n", "expected a mapping of sections"),
    ("42\n", "expected a mapping of sections"),
    ("just text\n", "expected a mapping of sections"),
    ("yoyo:\n  m: 0.05\nyoyo:\n  m: 0.06\n", "duplicate key 'yoyo' at line 3 (first at line 1)"),
    ("yoyo:\n  m: 0.05\n  m: 0.06\n", "duplicate key 'm' at line 3 (first at line 2)"),
    ("yoyo: {m: 0.05, m: 0.06}\n", "duplicate key 'm' at line 1"),
    ("yoyo:\n  m: [" * 1 + "[" * 5000 + "\n", "nested too deeply"),
    ("yoyo: 3\n", "yoyo: expected a mapping of keys"),
    ("1: 2\nfoo: 3\n", "1: unknown section"),
    ("yoyo:\n  m: !!python/object:os.system ls\n", "not valid YAML at line 2"),
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "not UTF-8 text"),
    ("yoyo:\n  m: 0.05 # \xe9\n".encode("latin-1"), "not UTF-8 text"),
    (b"yoyo:\n  m: \x00\n", "not valid YAML"),
])
def test_bad_config_files(tmp_path, text, match):
    assert match in _config_error(tmp_path, text)


def test_config_file_size_and_directory(tmp_path):
    big = tmp_path / "big.yaml"
    big.write_text("# padding\n" * 200_000)          # 2 MB of comments
    code, _, err = _run(["config", "--config", str(big)])
    assert code == 2 and "allowed at most 1000000" in err and err.count("\n") == 1
    code, _, err = _run(["config", "--config", str(tmp_path)])
    assert code == 2 and "is a directory" in err and err.count("\n") == 1


def test_anchors_and_aliases_are_allowed(tmp_path):
    """Anchors are standard YAML; one value shared by the plant and the model's belief."""
    f = tmp_path / "c.yaml"
    f.write_text("yoyo: &yo\n  J: 6.6e-5\n  m: 0.05\nmodel:\n  params: *yo\n"
                 "detector:\n  <<: {threshold: 0.2, release: 0.05}\n  release: 0.04\n")
    cfg = load_config(f)
    assert cfg.yoyo.J == cfg.model_params.J == 6.6e-5 and cfg.model.params == {"J": 6.6e-5, "m": 0.05}
    assert cfg.detector.threshold == 0.2 and cfg.detector.release == 0.04   # merge, then override


def test_alias_bomb_is_one_line_and_quick(tmp_path):
    """A "billion laughs" document (2^30 leaves if expanded) is rejected from its top level."""
    lines = ["a0: &a0 [1, 1]"] + [f"a{i}: &a{i} [*a{i - 1}, *a{i - 1}]" for i in range(1, 30)]
    lines.append("yoyo:\n  m: *a29")
    err = _config_error(tmp_path, "\n".join(lines) + "\n")
    assert "a0: unknown section" in err and len(err) < 300


def test_deeply_nested_set_value_is_one_short_line():
    code, _, err = _run(["config", "--set", "yoyo.m=" + "[" * 40 + "1" + "]" * 40])
    assert code == 2 and err.count("\n") == 1 and len(err) < 300, err
    code, _, err = _run(["config", "--set", "yoyo.m=" + "[" * 5000 + "1" + "]" * 5000])
    assert code == 2 and err.count("\n") == 1 and len(err) < 300, err


# -- command-line arguments of every subcommand ---------------------------------------------------

def _flags() -> dict[str, list[str]]:
    """Every subcommand's flags, from the parser itself (a new subcommand is fuzzed too)."""
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return {name: sorted({o for a in p._actions for o in a.option_strings if o not in ("-h", "--help")})
            for name, p in sub.choices.items()}


FLAGS = _flags()
VALUES = st.sampled_from(["1", "0", "-1", "nan", "inf", "-inf", "1e400", "1e-300", "abc", "",
                          "mujoco", "analytic", "rk4", "RK45", "x=1", "yoyo.m=0.05", "--",
                          "/dev/full", "/proc/x", "/nonexistent/x", ".", "..", "\n", "é",
                          "10000000000", "3.5", "0x10", "1_0"]) | st.text(max_size=12)


def test_every_subcommand_takes_the_common_flags():
    assert set(FLAGS) == set(SUBCOMMANDS)
    for name, flags in FLAGS.items():
        assert {"--config", "--set", "--json"} <= set(flags), name


@settings(max_examples=examples(300))
@given(cmd=st.sampled_from(sorted(FLAGS)), data=st.data())
def test_any_argv(cmd, data):
    """Random flags and values for each subcommand: parsed (the subcommand's work replaced by a
    stub, so that no physics runs) or one line, exit 2."""
    tokens = data.draw(st.lists(st.sampled_from(FLAGS[cmd]) | VALUES, max_size=6), label="argv")
    fuzz_case()
    mod = __import__(SUBCOMMANDS[cmd], fromlist=["run"])
    with scratch_dir() as d, contextlib.chdir(d):      # relative --json paths land in d
        with mock.patch.object(mod, "run", lambda args, cfg: {}):
            code, _, err = _run([cmd, *tokens])
    assert_ok_or_one_line(code, err)
    assert_dev_full_intact()


BAD_DURATIONS = st.sampled_from(["0", "-1", "-0", "nan", "inf", "-inf", "1e400", "abc", "", " ",
                                 "1e9", "86401", "1,5", "0x1"]) | st.floats(max_value=0.0).map(repr)


@settings(max_examples=examples(120))
@given(cmd=st.sampled_from(["run", "simulate", "verify-model", "soak"]), value=BAD_DURATIONS)
def test_bad_durations(cmd, value):
    fuzz_case()
    code, _, err = _run([cmd, "--duration", value])
    assert code == 2 and err.count("\n") == 1 and "--duration" in err, err


@settings(max_examples=examples(40))
@given(value=st.integers(max_value=0) | st.integers(min_value=101) | st.just("x") | st.just("2.5"))
def test_bad_repeat(value):
    fuzz_case()
    code, _, err = _run(["bench", "--repeat", str(value)])
    assert code == 2 and err.count("\n") == 1 and "--repeat" in err, err


# -- output paths ------------------------------------------------------------------------------


def _bad_path(kind: str, d: Path, name: str) -> str:
    regular = d / "a-file"
    regular.write_text("x")
    return {
        "under-a-file": str(regular / name),
        "proc": f"/proc/{name}",
        "directory": str(d),
        "dev-full": "/dev/full",
        "missing-dir": str(d / "missing" / name),
        "too-long": str(d / (name * 300)[:300]),
        "nul": str(d / (name + "\x00")),
        "dot": str(d) + "/.",
    }[kind]


BAD_KINDS = ["under-a-file", "proc", "directory", "dev-full", "missing-dir", "too-long", "nul", "dot"]
NAMES = st.text(string.ascii_letters + string.digits + "-_.", min_size=1, max_size=12).filter(
    lambda s: s not in (".", ".."))
# (argv before the path, the flag); the .rrd is streamed by Rerun's FileSink, so it must be a
# regular file: /dev/full is refused before the work
OUTPUTS = [
    (["config"], "--json"),
    (["simulate", "--plant", "analytic", "--duration", "0.01", "--no-rerun"], "--csv"),
    (["simulate", "--plant", "analytic", "--duration", "0.01"], "--rrd"),
    (["run", "--duration", "0.01", "--no-progress"], "--rrd"),
    (["verify-model", "--duration", "0.01"], "--out"),
]


@settings(max_examples=examples(200))
@given(out=st.sampled_from(OUTPUTS), kind=st.sampled_from(BAD_KINDS), name=NAMES)
def test_unwritable_output_paths(out, kind, name):
    argv, flag = out
    if flag in ("--csv", "--json") and kind == "dev-full":
        return                       # written in place and fails at the end: test_dev_full_json
    if flag == "--out" and kind in ("directory", "dot", "dev-full"):
        return                       # a prefix: --out DIR writes DIR.csv and DIR.png beside it
    fuzz_case()
    with scratch_dir() as d:
        path = _bad_path(kind, d, name)
        before = sorted(p.name for p in d.iterdir())
        code, out_text, err = _run([*argv, flag, path])
        after = sorted(p.name for p in d.iterdir())
    assert code == 2 and err.count("\n") == 1 and flag in err and "Traceback" not in err, err
    assert out_text == ""                          # refused before any work
    assert after == before                         # nothing half-written, no temporary left
    assert_dev_full_intact()


def test_dev_full_json_is_one_line_and_keeps_the_device(tmp_path):
    code, _, err = _run(["config", "--json", "/dev/full"])
    assert code == 2 and err.count("\n") == 1 and "No space left on device" in err
    assert_dev_full_intact()
    code, _, err = _run(["simulate", "--plant", "analytic", "--duration", "0.01", "--no-rerun",
                         "--csv", "/dev/full"])
    assert code == 2 and err.count("\n") == 1 and "No space left on device" in err
    assert_dev_full_intact()
    assert _run(["config", "--json", "/dev/null"])[0] == 0
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    """A write that fails half-way (disk full) leaves the previous file whole, no temporary."""
    out = tmp_path / "out.json"
    out.write_text('{"old": true}\n')
    real_fdopen = os.fdopen

    class Full(io.RawIOBase):
        def __init__(self, fd):
            self.fh = real_fdopen(fd, "wb")

        def write(self, b):
            self.fh.write(b[: len(b) // 2])
            raise OSError(28, "No space left on device")

        def __exit__(self, *exc):
            self.fh.close()

    with mock.patch.object(files.os, "fdopen", lambda fd, mode: Full(fd)):
        code, _, err = _run(["config", "--json", str(out)])
    assert code == 2 and err.count("\n") == 1 and "No space left on device" in err
    assert out.read_text() == '{"old": true}\n'
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]


def test_json_through_a_symlink_replaces_the_target(tmp_path):
    target = tmp_path / "real.json"
    target.write_text("{}")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    assert _run(["config", "--json", str(link)])[0] == 0
    assert link.is_symlink() and "config" in json.loads(target.read_text())


def test_written_files_follow_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        assert _run(["config", "--json", str(tmp_path / "a.json")])[0] == 0
    finally:
        os.umask(old)
    assert stat.S_IMODE(os.stat(tmp_path / "a.json").st_mode) == 0o644


# -- the three inputs of issue 12's "Why", through the real console script ---------------------


@pytest.mark.parametrize("args, match", [
    (["--set", "observer.poles=[2,3]"], "observer.poles[0]: 2 is not strictly inside the unit circle"),
    (["--rrd", "/proc/yoyo-test/run.rrd"], "--rrd /proc/yoyo-test/run.rrd: directory /proc/yoyo-test "
                                           "does not exist"),
    (["--rrd", "/proc/run.rrd"], "--rrd /proc/run.rrd: cannot create a file in /proc"),
    (["--rrd", str(ROOT / "pyproject.toml" / "run.rrd")], "is not a directory"),
    (["--set", "yoyo.l=0.0001"], "yoyo.l: 0.0001 m is too short to wind"),
])
def test_issue_inputs_fail_with_one_line(args, match):
    exe = Path(sys.executable).with_name("yoyo")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "yoyo.tools.cli.main"]
    proc = subprocess.run([*cmd, "run", "--duration", "5", "--no-progress", *args],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and match in proc.stderr, proc.stderr
