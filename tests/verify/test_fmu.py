"""FMI 2.0 co-simulation FMUs (cfgen fmu, cfgen build --fmu), checked with FMPy as the client.

The closed-loop FMU against `cfgen simulate --c` (simulate.c_run), the controller FMU against the C
controller on a recorded trajectory, two instances in one process, FMPy's own validation, a build
from the FMU's sources alone, the zip's bytes, and the command line's refusals.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from conftest import ROOT
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from cfgen import family, generate
from cfgen import spec as specmod
from cfgen.app import simulate
from cfgen.core.errors import SpecError
from cfgen.oracle import twins
from cfgen.verify import fmu

pytestmark = [pytest.mark.xdist_group("fmu"), pytest.mark.slow]  # one worker builds the module fixtures' FMUs once
DURATION = {"paper": 20.0, "order3": 5.0, "paper_float": 5.0}


def case_spec(name: str) -> specmod.Spec:
    """paper: double, y_r through the filter; order3: exact reference (y_r, y_r'), zoh-rk4; paper_float: float."""
    if name == "order3":
        return family.spec(3)
    paper = specmod.load(ROOT / "examples" / "paper.toml")
    return paper if name == "paper" else paper.renamed("paper_float").with_codegen(real="float")


@pytest.fixture(scope="module", params=sorted(DURATION))
def case(request, tmp_path_factory):
    """(spec, its generated folder, {file name: path} of its two FMUs, the `cfgen simulate --c` trajectory)."""
    sp = case_spec(request.param)
    root = tmp_path_factory.mktemp(f"fmu-{sp.name}")
    generate.build(sp, root / sp.name)
    written = fmu.write(root / sp.name, root / "fmu")
    traj = simulate.c_run(sp, DURATION[sp.name]).traj
    return sp, root / sp.name, {p.name: p for p in written.files}, traj


def relative(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


def recorded_input(sp: specmod.Spec, traj) -> np.ndarray:
    """The closed loop's x_k and reference at t_k as FMPy's input signals."""
    nr = 2 if sp.design.reference == "exact" else 1
    refs = ["y_r", "dy_r"][:nr]
    sig = np.zeros(len(traj.t), dtype=[("time", float)] + [(s, float) for s in (*sp.plant.states, *refs)])
    sig["time"] = traj.t
    for i, s in enumerate(sp.plant.states):
        sig[s] = traj.x[:, i]
    reference = twins.of(sp)
    r = np.array([np.atleast_1d(np.asarray(reference.reference_input(t), dtype=float)) for t in traj.t])
    for j, name in enumerate(refs):
        sig[name] = r[:, j]
    return sig


@pytest.mark.slow
def test_both_fmus_pass_fmpy_validation(case):
    sp, _, files, _ = case
    for name, path in files.items():
        assert validate_fmu(str(path)) == [], name
        md = read_model_description(str(path))
        assert md.fmiVersion == "2.0" and md.coSimulation.canBeInstantiatedOnlyOncePerProcess is False
        assert float(md.defaultExperiment.stepSize) == sp.codegen.dt
        with zipfile.ZipFile(path) as zf:
            names = zf.namelist()
        assert f"binaries/linux64/{md.coSimulation.modelIdentifier}.so" in names
        assert f"sources/{sp.name}.c" in names and "sources/fmi2Functions.h" in names


@pytest.mark.slow
def test_closed_loop_fmu_equals_cfgen_simulate_c(case):
    sp, _, files, traj = case
    res = simulate_fmu(str(files[f"{sp.name}_loop.fmu"]), stop_time=DURATION[sp.name], output_interval=sp.codegen.dt)
    assert len(res) == len(traj.t)
    assert np.array_equal(res["time"], traj.t)
    for i, s in enumerate(sp.plant.states):
        assert relative(res[s], traj.x[:, i]) <= 1e-12, s
    assert relative(res["u"], traj.u) <= 1e-12
    assert relative(res["y_r"], traj.y_r) <= 1e-12
    assert np.array_equal(res["status"][:-1], traj.status[:-1])  # the last C sample is NAME_output's
    assert res["refused"][-1] == 0


@pytest.mark.slow
def test_controller_fmu_on_a_recorded_trajectory_gives_the_c_u(case):
    """Driven by FMPy with the closed loop's x_k and reference as inputs, the FMU's u after the step from
    t_k is the C's u_k."""
    sp, _, files, traj = case
    res = simulate_fmu(str(files[f"{sp.name}.fmu"]), stop_time=DURATION[sp.name], output_interval=sp.codegen.dt,
                       input=recorded_input(sp, traj))
    assert len(res) == len(traj.t)
    assert res["u"][0] == 0.0  # u_last of NAME_init, before the first sample
    assert relative(res["u"][1:], traj.u[:-1]) <= 1e-12
    assert np.array_equal(res["status"][1:], traj.status[:-1])


def _slave(unzipped, name: str, start: float = 0.0) -> tuple[FMU2Slave, dict[str, int]]:
    md = read_model_description(unzipped)
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=name)
    s.instantiate()
    s.setupExperiment(startTime=start)
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s, {v.name: v.valueReference for v in md.modelVariables}


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    """The paper example's folder, FMUs unzipped, and its `cfgen simulate --c` run over 2 s."""
    sp = case_spec("paper")
    root = tmp_path_factory.mktemp("fmu-paper-two")
    generate.build(sp, root / "paper")
    files = fmu.build(root / "paper")
    unzipped = {}
    for name, data in files.items():
        (root / name).write_bytes(data)
        unzipped[name] = extract(str(root / name))
    return sp, root, unzipped, simulate.c_run(sp, 2.0).traj


@pytest.mark.slow
def test_two_controller_instances_in_one_process_do_not_share_state(paper):
    sp, _, unzipped, traj = paper
    sig = recorded_input(sp, traj)
    (a, vr), (b, _) = _slave(unzipped["paper.fmu"], "a"), _slave(unzipped["paper.fmu"], "b")
    ins = [vr[s] for s in (*sp.plant.states, "y_r")]
    ua, ub = [], []
    for k, t in enumerate(traj.t[:-1]):
        row = [float(sig[n][k]) for n in (*sp.plant.states, "y_r")]
        a.setReal(ins, row)
        b.setReal(ins, [0.5 * v for v in row])  # another loop's measurements
        a.doStep(t, sp.codegen.dt)
        b.doStep(t, sp.codegen.dt)
        ua.append(a.getReal([vr["u"]])[0])
        ub.append(b.getReal([vr["u"]])[0])
    a.terminate(), b.terminate(), a.freeInstance(), b.freeInstance()
    assert relative(ua, traj.u[:-1]) <= 1e-12
    assert relative(ub, traj.u[:-1]) > 1e-3  # b really ran on other inputs


@pytest.mark.slow
def test_two_closed_loop_instances_in_one_process_do_not_share_state(paper):
    sp, _, unzipped, traj = paper
    dt = sp.codegen.dt
    (a, vr), (b, _) = _slave(unzipped["paper_loop.fmu"], "a"), _slave(unzipped["paper_loop.fmu"], "b")
    xa = [a.getReal([vr["x1"]])[0]]
    for k in range(len(traj.t) - 1):
        a.doStep(k * dt, dt)
        if k % 2 == 0:
            b.doStep(k * dt, 2 * dt)  # b runs at its own pace: two samples per step
        xa.append(a.getReal([vr["x1"]])[0])
    xb = b.getReal([vr["x1"]])[0]
    a.terminate(), b.terminate(), a.freeInstance(), b.freeInstance()
    assert relative(xa, traj.x[:, 0]) <= 1e-12
    assert xb == traj.x[-1, 0]  # the same run, in steps of two samples


def test_a_step_must_be_whole_samples(paper):
    sp, _, unzipped, _ = paper
    a, _ = _slave(unzipped["paper_loop.fmu"], "a")
    with pytest.raises(Exception, match="fmi2DoStep"):
        a.doStep(0.0, 1.5 * sp.codegen.dt)
    with pytest.raises(Exception, match="fmi2DoStep"):
        a.doStep(3 * sp.codegen.dt, sp.codegen.dt)  # not where the last step ended
    a.doStep(0.0, sp.codegen.dt)
    a.terminate(), a.freeInstance()


@pytest.mark.slow
def test_the_sources_alone_build_the_same_fmu(paper, tmp_path):
    """The FMU without its binary, compiled by FMPy from sources/ (its CMake project), gives the same loop."""
    from fmpy.build import build_platform_binary

    sp, _, unzipped, traj = paper
    src = tmp_path / "unzipped"
    shutil.copytree(unzipped["paper_loop.fmu"], src)
    shutil.rmtree(src / "binaries")
    (tmp_path / "build").mkdir()
    build_platform_binary(src, build_dir=tmp_path / "build")
    assert (src / "binaries" / "linux64" / "paper_loop.so").is_file()
    res = simulate_fmu(str(src), stop_time=2.0, output_interval=sp.codegen.dt)
    assert relative(res["u"], traj.u) <= 1e-12 and relative(res["x1"], traj.x[:, 0]) <= 1e-12


@pytest.mark.slow
def test_the_fmu_zip_is_the_same_bytes_on_every_build(paper, tmp_path):
    sp, root, _, _ = paper
    generate.build(sp, tmp_path / "elsewhere" / "paper")  # another path, another time
    again = fmu.build(tmp_path / "elsewhere" / "paper")
    for name, data in again.items():
        assert data == (root / name).read_bytes(), name
        with zipfile.ZipFile(root / name) as zf:
            infos = zf.infolist()
        assert [i.filename for i in infos] == sorted(i.filename for i in infos)
        assert {i.date_time for i in infos} == {fmu.FIXED_TIME}
        assert {i.compress_type for i in infos} == {zipfile.ZIP_STORED}


def test_a_state_named_like_an_fmu_variable_is_refused(paper_dict, tmp_path):
    paper_dict["plant"].update(states=["u", "x2"], f=["2*u^2", "u + cos(x2)"])
    sp = specmod.from_dict(paper_dict)
    generate.build(sp, tmp_path / "paper")
    with pytest.raises(SpecError, match="state 'u' has the name of one of the FMU's own variables"):
        fmu.build(tmp_path / "paper")


def cfgen(*args, cwd):
    return subprocess.run([sys.executable, "-m", "cfgen", *map(str, args)], capture_output=True, text=True, cwd=cwd)


def test_cfgen_fmu_refuses_a_folder_that_is_not_cfgens_in_one_line(tmp_path):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("not a controller")
    res = cfgen("fmu", "mine", cwd=tmp_path)
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.count("\n") == 1 and "not a cfgen generated folder" in res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]  # nothing written


@pytest.mark.slow
def test_cfgen_fmu_refuses_an_edited_folder_and_a_foreign_target(paper, tmp_path):
    sp, root, _, _ = paper
    shutil.copytree(root / "paper", tmp_path / "paper")
    (tmp_path / "theirs").mkdir()
    (tmp_path / "theirs" / "keep.txt").write_text("someone's")
    res = cfgen("fmu", "paper", "--out", "theirs", cwd=tmp_path)
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "not a folder cfgen made" in res.stderr
    assert [p.name for p in (tmp_path / "theirs").iterdir()] == ["keep.txt"]
    with open(tmp_path / "paper" / "paper.c", "a") as fh:
        fh.write("/* edited */\n")
    res = cfgen("fmu", "paper", cwd=tmp_path)
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "edited by hand" in res.stderr
    assert not (tmp_path / "fmu").exists()


@pytest.mark.slow
def test_cfgen_build_fmu_writes_both_fmus(tmp_path):
    res = cfgen("build", "--order", 1, "--out", "o1", "--fmu", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    for name in ("order1.fmu", "order1_loop.fmu"):
        assert f"wrote {tmp_path.joinpath('fmu', 'order1', name).relative_to(tmp_path)}" in res.stdout
        assert validate_fmu(str(tmp_path / "fmu" / "order1" / name)) == []
    res = cfgen("build", "--order", 1, "--out", "o1", "--fmu", "o1", cwd=tmp_path)
    assert res.returncode == 2 and "a folder of their own" in res.stderr


@pytest.mark.slow
def test_the_spec_s_units_are_the_variables_units(tmp_path):
    sp = specmod.load(ROOT / "examples" / "arm.toml")  # rad, rad/s, A; u in V
    generate.build(sp, tmp_path / "arm")
    for name, data in fmu.build(tmp_path / "arm").items():
        (tmp_path / name).write_bytes(data)
        assert validate_fmu(str(tmp_path / name)) == [], name
        md = read_model_description(str(tmp_path / name))
        units = {v.name: v.unit for v in md.modelVariables}
        assert units == {"q": "rad", "w": "rad/s", "i": "A", "y_r": "rad", "u": "V", "status": None, "refused": None}
        assert sorted(u.name for u in md.unitDefinitions) == ["A", "V", "rad", "rad/s"]


def test_the_fmu_is_compiled_with_the_project_s_strict_flags():
    from conftest import STRICT, STRICT_FLOAT

    assert set(STRICT) - {"-std=c99"} <= set(fmu.WARNINGS) and "-Werror" in fmu.WARNINGS
    assert set(STRICT_FLOAT) - set(STRICT) <= set(fmu.FLOAT_WARNINGS)
    assert "-ffp-contract=off" in fmu.CFLAGS  # the binding's: bit for bit the loop of cfgen simulate --c


@pytest.mark.slow
def test_the_wrapper_is_clean_under_asan_and_ubsan(paper, tmp_path):
    """tests/data/fmu_driver.c, a small C master, runs two closed-loop instances and every refusal path of
    the wrapper, compiled with the FMU's sources under AddressSanitizer and UndefinedBehaviorSanitizer."""
    sp, _, unzipped, traj = paper
    src = f"{unzipped['paper_loop.fmu']}/sources"
    guid = read_model_description(unzipped["paper_loop.fmu"]).guid
    exe, driver = tmp_path / "driver", ROOT / "tests" / "data" / "fmu_driver.c"
    subprocess.run(["gcc", "-std=c99", "-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
                    "-ffp-contract=off", "-Wall", "-Wextra", "-pedantic", "-Werror", f"-I{src}", f'-DGUID="{guid}"',
                    f"-DSTEPS={len(traj.t) - 1}", f"-DDT={sp.codegen.dt!r}", str(driver), f"{src}/paper.c",
                    f"{src}/paper_plant.c", f"{src}/paper_loop.c", "-lm", "-o", str(exe)], check=True)
    res = subprocess.run([str(exe)], capture_output=True, text=True)
    assert res.returncode == 0 and res.stderr == "", res.stderr
    xa, xb = map(float, res.stdout.split()[1:])
    assert xa == xb and relative(xa, traj.x[-1, 0]) <= 1e-12


@pytest.mark.slow
def test_the_closed_loop_fmu_stops_with_an_error_where_the_plant_diverges(paper_dict, tmp_path):
    """x' = x^3 + u from x = 10 escapes in a few ms: the FMU refuses the step that would make x infinite,
    and up to there it is the loop of cfgen simulate --c (which stops at |x| > 1e6)."""
    paper_dict.update(plant={"order": 1, "g": ["1"], "f": ["x1^3"]}, initial={"x": [10]},
                      control={"k": [1], "eps": 1, "sigma": 0.1, "h": 20}, filter={"beta": 50, "gamma": 2})
    paper_dict.pop("guard", None)
    sp = specmod.from_dict(paper_dict)
    generate.build(sp, tmp_path / sp.name)
    (tmp_path / "loop.fmu").write_bytes(fmu.build(tmp_path / sp.name)[f"{sp.name}_loop.fmu"])
    traj = simulate.c_run(sp, 0.5).traj
    assert traj.diverged
    s, vr = _slave(extract(str(tmp_path / "loop.fmu")), "a")
    x = [s.getReal([vr["x1"]])[0]]
    with pytest.raises(Exception, match="fmi2DoStep"):
        for k in range(500):
            s.doStep(k * sp.codegen.dt, sp.codegen.dt)
            x.append(s.getReal([vr["x1"]])[0])
    finite = traj.x[np.isfinite(traj.x[:, 0]), 0]  # cfgen simulate's run ends with the escaping sample
    assert s.getReal([vr["x1"]])[0] == x[-1] and len(x) == len(finite) < len(traj.t)
    assert relative(x, finite) <= 1e-12


def test_the_binaries_export_the_fmi2_functions_only(paper):
    """-fvisibility=hidden: NAME_step and the wrapper's helpers stay inside the library."""
    _, _, unzipped, _ = paper
    for name, folder_path in unzipped.items():
        lib = f"{folder_path}/binaries/linux64/{name.removesuffix('.fmu')}.so"
        out = subprocess.run(["nm", "-D", "--defined-only", lib], capture_output=True, text=True, check=True).stdout
        symbols = {line.split()[-1] for line in out.splitlines() if line.strip()}
        assert {"fmi2Instantiate", "fmi2DoStep", "fmi2GetReal", "fmi2SetReal", "fmi2FreeInstance"} <= symbols
        assert all(s.startswith("fmi2") for s in symbols), sorted(s for s in symbols if not s.startswith("fmi2"))
