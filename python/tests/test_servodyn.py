"""The Python bindings against the command line: the same tables bit for bit, the same
error messages, partial results of failed runs, replay, check, and the Dask sweep against
the serial one."""

import csv
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import servodyn

ROOT = pathlib.Path(__file__).resolve().parents[2]
THREE_BAR = str(ROOT / "trajectories" / "three_bar.toml")
BINARY = os.environ.get("SERVODYN_BIN", str(ROOT / "target" / "release" / "servodyn"))


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array([[float(x) for x in r] for r in rows[1:]])


def cli(*args):
    return subprocess.run([BINARY, *args], capture_output=True, text=True)


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "run"
    done = cli("run", THREE_BAR, "--out", str(out), "--quiet")
    assert done.returncode == 0, done.stderr
    return out


def test_arrays_equal_the_command_lines_csv_files_bit_for_bit(cli_run):
    run = servodyn.Scenario.load(THREE_BAR).run()
    for name, columns, values in [
        ("states.csv", run.state_columns, run.states),
        ("energy.csv", run.energy_columns, run.energy),
        ("torques.csv", run.torque_columns, run.torques),
    ]:
        header, table = read_csv(cli_run / name)
        assert header == columns, name
        # The CSV writes each number in its shortest round-trip form: equal means bit for bit.
        assert np.array_equal(table, values, equal_nan=True), name
    assert np.array_equal(run.t[:, 0], run.states[:, 0])


def test_overrides_are_the_command_lines_set():
    s = servodyn.Scenario.load(THREE_BAR, set={"joints.joint3.friction.d": 0.0, "time.end": 1.0})
    run = s.run()
    assert run.states[-1, 0] == pytest.approx(1.0)


def test_scenario_errors_carry_the_command_lines_message():
    with pytest.raises(servodyn.ScenarioError) as e:
        servodyn.Scenario.load(THREE_BAR, set={"joints.joint3.friction.d": -1.0})
    done = cli("run", THREE_BAR, "--set", "joints.joint3.friction.d=-1.0", "--out", "/nonexistent/never")
    assert done.returncode != 0
    assert str(e.value) in done.stderr, (str(e.value), done.stderr)
    with pytest.raises(servodyn.ScenarioError, match="line"):
        servodyn.Scenario.from_toml("[time]\ndt = 'fast'\n")


def test_a_failing_servo_run_raises_with_its_partial_result():
    s = servodyn.Scenario.load(THREE_BAR, set={"servos.com3.point": [0.0, 1.5]})
    with pytest.raises(servodyn.RunError) as e:
        s.run()
    partial = e.value.partial
    assert "Newton failed" in str(e.value)
    assert 1 < partial.states.shape[0] < 126
    assert partial.failure == str(e.value)
    # What it computed up to there holds the energy balance (relative to E = max(T + |V|)).
    scale = np.max(np.abs(partial.energy[:, 1]) + np.abs(partial.energy[:, 2]))
    assert np.max(np.abs(partial.energy[:, 6])) < 1e-12 * scale


def test_torque_limits_and_summary():
    run = servodyn.Scenario.load(THREE_BAR).run(torque_limits=["tau2=5000"])
    assert run.summary["actuators"]["tau2"]["peak"] <= 5000 * (1 + 1e-9)
    assert run.summary["actuators"]["tau2"]["saturated_time"] > 0
    assert any(line.startswith("torque") for line in run.summary["lines"])


def test_replay_of_the_servo_torques_follows_the_path():
    s = servodyn.Scenario.load(THREE_BAR)
    run = s.run()
    replayed = s.replay(run.torques[:, 1:3])
    error = replayed.states[:, replayed.state_columns.index("com3.error")]
    assert error.max() < 1e-8


def test_check_reports_the_internal_dynamics():
    report = servodyn.Scenario.load(THREE_BAR).check()
    assert report["verdict"] == "stable" and report["dimension"] == 2
    assert report["growth_rate"] < 0
    assert report["passive_links"][0]["inside"]
    assert any(line.startswith("verdict") for line in report["lines"])


def test_to_pandas_and_compare():
    pd = pytest.importorskip("pandas")
    runs = servodyn.compare(servodyn.Scenario.load(THREE_BAR), [{"joints.joint3.friction.d": d} for d in (0.0, 3000.0)])
    assert len(runs) == 2
    tables = next(iter(runs.values())).to_pandas()
    assert isinstance(tables["torques"], pd.DataFrame) and list(tables["torques"].columns)[:3] == ["t", "tau1", "tau2"]


def test_the_dask_sweep_on_a_local_cluster_matches_the_serial_one():
    pytest.importorskip("dask.distributed")
    sys.path.insert(0, str(ROOT / "python" / "examples"))
    import dask_sweep

    dampings, points = (0.0, 3000.0), (0.0, 0.5)
    distributed = dask_sweep.main(None, dampings, points)
    serial = dask_sweep.serial(dampings, points)
    assert len(distributed) == 4
    assert distributed.equals(serial), (distributed, serial)


def test_animate_writes_the_gif_of_a_run_directory(cli_run, tmp_path):
    gif = tmp_path / "run.gif"
    frames = servodyn.animate(str(cli_run), str(gif), fps=10.0, size=(400, 300))
    # 2.5 s at 10 frames per second, frame 0 included.
    assert frames == 26
    data = gif.read_bytes()
    assert data[:6] == b"GIF89a"
    assert int.from_bytes(data[6:8], "little") == 400
    assert int.from_bytes(data[8:10], "little") == 300
    with pytest.raises(servodyn.ScenarioError, match="neither a run directory"):
        servodyn.animate(str(tmp_path / "absent"), str(tmp_path / "x.gif"))
    assert not (tmp_path / "x.gif").exists()
