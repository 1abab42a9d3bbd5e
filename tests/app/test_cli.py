"""The command line, as a user runs it: exit codes, one-line errors, nothing half-written."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest
from conftest import ROOT

from cfgen.core import output


def cfgen(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "cfgen", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd or ROOT)


@pytest.mark.slow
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


@pytest.mark.slow
def test_verify_fails_on_a_wrong_controller(tmp_path):
    out = tmp_path / "p"
    assert cfgen("build", "--order", 2, "--out", out).returncode == 0
    c = (out / "order2.c").read_text()
    from cfgen import family

    first = f"w0 = {-float(family.design(2)['control']['k'])!r};"  # -k, the first constant of the output kernel
    assert first in c
    (out / "order2.c").write_text(c.replace(first, first.replace(";", "00001;"), 1))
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


@pytest.mark.slow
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


@pytest.mark.slow
def test_build_order_warns_for_a_member_that_does_not_track(tmp_path):
    """cfgen/family/rule.py's caveat: N = 9 diverges in the documented loop; N = 3 is quiet about it."""
    bad = cfgen("build", "--order", 9, "--out", tmp_path / "o9")
    good = cfgen("build", "--order", 3, "--out", tmp_path / "o3")
    assert bad.returncode == 0 and good.returncode == 0, (bad.stderr, good.stderr)
    assert "cfgen: warning: the built-in order-9 member does not track" in bad.stderr
    assert "does not track" not in good.stderr


# ---------------------------------------------------------------- issue #18: error lines, environment, order 1

def _one_error_line(res, status=2) -> str:
    assert res.returncode == status and "Traceback" not in res.stderr, (res.returncode, res.stderr)
    lines = res.stderr.splitlines()
    assert len(lines) == 1 and res.stderr.endswith("\n"), res.stderr
    return lines[0]


def test_an_os_error_names_its_file_on_one_line(tmp_path, monkeypatch, capsys):
    """The OSError branch printed the file name raw: a newline in it split the error line."""
    from cfgen import generate
    from cfgen.app import cli

    missing = tmp_path / "no\nsuch" / "file"
    monkeypatch.setattr(generate, "generate", lambda *a, **k: open(missing))  # a real FileNotFoundError
    assert cli.main(["build", "--order", "1", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    shown = str(missing).replace("\n", "\\n")
    assert err == f"cfgen: error: {shown}: No such file or directory\n", err


@pytest.mark.slow
def test_a_full_disk_is_what_the_machine_lacks_not_a_bug(tmp_path):
    with open("/dev/full", "w") as full:  # every write fails with ENOSPC
        res = subprocess.run([sys.executable, "-m", "cfgen", "build", "--order", "1", "--out", str(tmp_path / "o")],
                             stdout=full, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    line = _one_error_line(res)
    assert line == "cfgen: error: No space left on device: this machine lacks free disk space (not a bug in cfgen)"


@pytest.mark.slow
def test_a_missing_compiler_is_what_the_machine_lacks_not_a_bug(tmp_path):
    out = tmp_path / "o1"
    assert cfgen("build", "--order", 1, "--out", out).returncode == 0
    env = {**os.environ, "CC": "no-such-cc"}
    res = subprocess.run([sys.executable, "-m", "cfgen", "verify", str(out), "--points", "5", "--duration", "0.1"],
                         capture_output=True, text=True, env=env, cwd=tmp_path)
    assert _one_error_line(res) == ("cfgen: error: C compiler 'no-such-cc' not found (set CC) (this machine "
                                    "lacks it; not a bug in cfgen)")
    broken = tmp_path / "cc"  # found, but it cannot be started: its interpreter is missing
    broken.write_text("#!/no/such/interpreter\n")
    broken.chmod(0o755)
    res = subprocess.run([sys.executable, "-m", "cfgen", "verify", str(out), "--points", "5", "--duration", "0.1"],
                         capture_output=True, text=True, env={**env, "CC": str(broken)}, cwd=tmp_path)
    assert _one_error_line(res).startswith(f"cfgen: error: cannot run {broken} (No such file or directory): "
                                           "this machine lacks the program"), res.stderr


@pytest.mark.slow
def test_echoed_user_text_is_bounded(tmp_path):
    """A 100 KB key made a 100 KB error line; every echo of the user's text is bounded now."""
    from cfgen.app import cli

    key = "k" * 100_000
    spec = tmp_path / "big.toml"
    spec.write_text((ROOT / "examples" / "paper.toml").read_text() + f"\n{key} = 1\n")
    for args in (["build", "--spec", spec, "--out", tmp_path / "o"],
                 ["check", ROOT / "examples" / "paper.toml", "--set", f"{key}=1"],
                 ["check", ROOT / "examples" / "paper.toml", "--set", f"k=[{'1,' * 50_000}1"],
                 ["build", "--order", 2, key]):
        line = _one_error_line(cfgen(*args, cwd=tmp_path))
        assert line.startswith("cfgen: error: ") and len(line) <= len("cfgen: error: ") + cli.LINE_MAX, len(line)
        assert "..." in line, line[:300]
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_order_1_exact_reference_without_compensation_builds_and_checks(tmp_path, capsys):
    """Issue #18: with ZOH, compensation = "none" and reference = "exact" the order-1 state is theta
    alone, 1-by-1, which CasADi slices as s[:0] into a 1-by-0 row: build and check crashed."""
    import tomli_w

    from cfgen import family
    from cfgen.app import cli
    from cfgen.spec import overrides

    sp = overrides.apply(family.spec(1), ["codegen.integrator=zoh-euler design.compensation=none "
                                          "design.reference=exact"])
    assert sp.control.theta_max is not None
    f = tmp_path / "o1.toml"
    f.write_text(tomli_w.dumps(sp.to_dict()))
    assert cli.main(["build", "--spec", str(f), "--out", str(tmp_path / "o")]) == 0, capsys.readouterr().err
    assert cli.main(["check", str(f), "--duration", "1"]) in (0, 1)
    err = capsys.readouterr().err
    assert "error" not in err, err
    res = cfgen("verify", tmp_path / "o", "--points", 50, "--duration", 1)
    assert res.returncode == 0 and "verdict: PASS" in res.stdout, res.stdout + res.stderr
