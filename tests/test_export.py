"""Trajectory export (CSV, NPZ, JSON, ROS YAML), atomic writes, and trajectory figures."""

import csv
import json

import numpy as np
import pytest
import yaml

from spmkit._io import atomic_write
from spmkit.report.figures import plot_avoidance_term, plot_joint_trajectory, save_figure
from spmkit.trajectory import Detour, JointTrajectory, avoidance_term
from spmkit.trajectory.export import (
    read_npz,
    ros_joint_trajectory,
    write_csv,
    write_json,
    write_npz,
    write_ros_yaml,
)


@pytest.fixture
def sample():
    tr = JointTrajectory([0.1, 0.2, 0.3], [0.5, -0.2, 1.0], 2.0, [Detour(0.5, 1.0, 3.0, [1, 0, 1])])
    return tr.sample(100.0)


def test_csv_has_units_and_round_trips(tmp_path, sample):
    p = tmp_path / "traj.csv"
    write_csv(sample, p)
    with open(p) as f:
        header = next(csv.reader(f))
    assert header[0] == "time [s]" and header[1] == "theta1 position [rad]"
    assert "theta3 jerk [rad/s^3]" in header and len(header) == 13
    data = np.loadtxt(p, delimiter=",", skiprows=1)
    np.testing.assert_array_equal(data[:, 0], sample.time)
    np.testing.assert_array_equal(data[:, 1:4], sample.position)
    np.testing.assert_array_equal(data[:, 10:13], sample.jerk)


def test_npz_and_json_round_trip(tmp_path, sample):
    meta = {"robot": "agile-eye", "working_mode": 0}
    write_npz(sample, tmp_path / "t.npz", meta)
    back, m = read_npz(tmp_path / "t.npz")
    assert m == meta
    np.testing.assert_array_equal(back.velocity, sample.velocity)
    write_json(sample, tmp_path / "t.json", meta)
    doc = json.loads((tmp_path / "t.json").read_text())
    assert doc["metadata"] == meta and doc["units"]["acceleration"] == "rad/s^2"
    np.testing.assert_array_equal(doc["acceleration"], sample.acceleration)


def test_ros_yaml_shape(tmp_path, sample):
    write_ros_yaml(sample, tmp_path / "t.yaml")
    msg = yaml.safe_load((tmp_path / "t.yaml").read_text())
    assert msg["joint_names"] == ["theta1", "theta2", "theta3"]
    assert len(msg["points"]) == len(sample)
    p = msg["points"][37]
    np.testing.assert_array_equal(p["positions"], sample.position[37])
    np.testing.assert_array_equal(p["velocities"], sample.velocity[37])
    t = p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"]
    assert t == pytest.approx(sample.time[37], abs=1e-9)
    assert msg == ros_joint_trajectory(sample)


def test_atomic_write_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")

    def boom(f):
        f.write("partial")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        atomic_write(target, boom)
    assert target.read_text() == "old"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["out.txt"]


def test_figures_are_written_and_plot_the_right_data(tmp_path, sample):
    fig = plot_avoidance_term("fig8")
    line = fig.axes[1].lines[0]
    np.testing.assert_allclose(line.get_ydata(), avoidance_term(line.get_xdata(), 1))
    paths = save_figure(fig, tmp_path / "fig8")
    assert [p.suffix for p in paths] == [".png", ".svg"]
    assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and paths[0].stat().st_size > 5000
    assert b"<svg" in paths[1].read_bytes()[:500]
    tr = JointTrajectory([0.1, 0.2, 0.3], [0.5, -0.2, 1.0], 2.0)
    fig = plot_joint_trajectory(tr, rate_hz=50)
    np.testing.assert_allclose(fig.axes[3].lines[1].get_ydata(), tr.sample(50).jerk[:, 1])
