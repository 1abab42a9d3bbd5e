"""The command line, as a user runs it: exit codes, one-line errors, nothing half-written."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest
from conftest import ROOT

from cfgen import output


def cfgen(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "cfgen", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd or ROOT)


def test_build_order3_and_verify(tmp_path):
    out = tmp_path / "o3"
    res = cfgen("build", "--order", 3, "--out", out)
    assert res.returncode == 0, res.stderr
    for name in ("order3.h", "order3.c", "order3_plant.h", "order3_plant.c", "spec.json", "README.md"):
        assert (out / name).is_file() and f"wrote {out / name}" in res.stdout
    assert "state: 10 reals" in res.stdout and "operations: output" in res.stdout
    res = cfgen("verify", out, "--points", 200, "--duration", 2)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "verdict: PASS" in res.stdout and "closed loop 2 s: u" in res.stdout


def test_build_default_folder_and_options(tmp_path):
    res = cfgen("build", "--spec", ROOT / "examples" / "paper.toml", "--name", "mine", "--real", "float",
                "--dt", 0.002, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    h = (tmp_path / "generated" / "mine" / "mine.h").read_text()
    assert "typedef float mine_real;" in h and "#define MINE_DT 0.002f" in h


def test_verify_fails_on_a_wrong_controller(tmp_path):
    out = tmp_path / "p"
    assert cfgen("build", "--order", 2, "--out", out).returncode == 0
    c = (out / "order2.c").read_text()
    assert "w0 = -3.0;" in c  # -k, the first constant of the output kernel
    (out / "order2.c").write_text(c.replace("w0 = -3.0;", "w0 = -3.000001;", 1))
    res = cfgen("verify", out, "--points", 50, "--duration", 1)  # caught as a hand edit first
    assert res.returncode == 2 and "order2.c was changed after cfgen wrote it" in res.stderr
    # a wrong controller whose files are consistent (as a bug in cfgen would make it): the numbers fail
    files = {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*"))
             if p.is_file() and p.name != output.MANIFEST}
    (out / output.MANIFEST).write_bytes(output.manifest(files))
    res = cfgen("verify", out, "--points", 50, "--duration", 1)
    assert res.returncode == 1 and "FAIL" in res.stdout


BAD = [
    (["build"], "one of the arguments --order --spec is required"),
    (["build", "--order", "0"], "--order: must be an integer from 1 to 32, got 0"),
    (["build", "--order", "x"], "invalid int value: 'x'"),
    (["build", "--spec", "missing.toml"], "missing.toml: cannot read spec file"),
    (["build", "--order", "2", "--name", "a-b"], "'a-b' is not a plain C identifier"),
    (["build", "--order", "2", "--dt", "-1"], "codegen.dt: must be > 0"),
    (["frobnicate"], "invalid choice: 'frobnicate'"),
    (["verify", "nowhere"], "not a cfgen generated folder"),
]


@pytest.mark.parametrize("args,message", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_user_errors_are_one_line_and_status_2(tmp_path, args, message):
    building = args[:1] == ["build"] and len(args) > 1
    res = cfgen(*args, "--out", tmp_path / "out") if building else cfgen(*args, cwd=tmp_path)
    assert res.returncode == 2, (res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cfgen: error: ") and message in lines[0], res.stderr
    assert "Traceback" not in res.stderr
    assert not (tmp_path / "out").exists() and not (tmp_path / "generated").exists()


def test_plain_cfgen_prints_the_usage_and_the_commands(tmp_path):
    """Issue #18: plain `cfgen` said "cfgen: error: cfgen: ... required: command", no usage."""
    res = cfgen(cwd=tmp_path)
    assert res.returncode == 2 and res.stdout == "" and "Traceback" not in res.stderr
    assert res.stderr.startswith("usage: cfgen ")
    for command in ("build", "verify", "simulate", "check", "tune"):
        assert re.search(rf"^ +{command} +\S", res.stderr, re.M), (command, res.stderr)
    assert res.stderr.splitlines()[-1] == "cfgen: error: no command given (cfgen COMMAND --help describes one)"
    assert "cfgen: error: cfgen:" not in cfgen("frobnicate", cwd=tmp_path).stderr  # "cfgen:" once
    assert not any(tmp_path.iterdir())


def test_bad_spec_file_writes_nothing(tmp_path):
    spec = (ROOT / "examples" / "paper.toml").read_text().replace('f = ["2*x1^2", "x1 + cos(x2)"]',
                                                                   'f = ["2*x1^2 + x2", "x1 + cos(x2)"]')
    p = tmp_path / "bad.toml"
    p.write_text(spec)
    res = cfgen("build", "--spec", p, "--out", tmp_path / "out")
    assert res.returncode == 2
    assert res.stderr.strip() == (f"cfgen: error: {p}: plant.f[1]: f_1 = '2*x1^2 + x2' depends on x2, "
                                  "but strict-feedback form allows only x1")
    assert not (tmp_path / "out").exists()


def test_build_order_warns_for_a_member_that_does_not_track(tmp_path):
    """cfgen/family.py's caveat: N = 9 diverges in the documented loop; N = 3 is quiet about it."""
    bad = cfgen("build", "--order", 9, "--out", tmp_path / "o9")
    good = cfgen("build", "--order", 3, "--out", tmp_path / "o3")
    assert bad.returncode == 0 and good.returncode == 0, (bad.stderr, good.stderr)
    assert "cfgen: warning: the built-in order-9 member does not track" in bad.stderr
    assert "does not track" not in good.stderr
