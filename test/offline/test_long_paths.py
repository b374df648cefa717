"""Long paths offline: trajectory files written chunk by chunk, ``tlp_plan`` window by window."""

import json

import numpy as np
import pytest

from tlp_planner_ros.core import parallel
from tlp_planner_ros.core.cases import mold_case
from tlp_planner_ros.core.planner import plan
from tlp_planner_ros.offline import request as request_module
from tlp_planner_ros.offline.cli import EXIT_OK, main
from tlp_planner_ros.offline.plotting import Thinned
from tlp_planner_ros.offline.writers import open_writer


@pytest.fixture(scope='module')
def short_mold():
    """Four lines of the mould pass, 60 mm each (about 600 grid points), planned whole."""
    problem = mold_case(lines=4, line_length=60.0)
    result = plan(problem)
    assert result.feasible, result.message
    return problem, result


@pytest.mark.parametrize('suffix', ['npz', 'csv'])
def test_a_file_written_in_chunks_holds_every_sample(short_mold, tmp_path, suffix):
    """Chunks of 1, 1 000 and the rest samples: the same file as in one piece."""
    trajectory = short_mold[1].trajectory
    cuts = [0, 1, 1001, len(trajectory)]
    target = tmp_path / f'chunks.{suffix}'
    with open_writer(str(target), ['x', 'y', 'z']) as writer:
        for first, last in zip(cuts[:-1], cuts[1:]):
            writer.write(trajectory.part(first, last))
    if suffix == 'npz':
        with np.load(target) as archive:
            for name in ('t', 'q', 'qd', 'qdd', 'qddd', 's'):
                np.testing.assert_array_equal(archive[name], getattr(trajectory, name))
            assert list(archive['joint_names']) == ['x', 'y', 'z']
    else:
        table = np.loadtxt(target, delimiter=',', skiprows=1)
        assert table.shape == (len(trajectory), 10)
        np.testing.assert_allclose(table[:, 4:7], trajectory.qd, rtol=1e-9, atol=1e-12)
    assert [p.name for p in tmp_path.iterdir()] == [target.name]  # no temporary left


def test_a_writer_left_by_an_error_leaves_no_file(short_mold, tmp_path):
    """An exception inside the block discards the file and its temporary members."""
    target = tmp_path / 'broken.npz'
    with pytest.raises(RuntimeError):
        with open_writer(str(target), ['x', 'y', 'z']) as writer:
            writer.write(short_mold[1].trajectory)
            raise RuntimeError('stop')
    assert list(tmp_path.iterdir()) == []


def test_thinning_keeps_every_kth_sample_of_the_motion(short_mold):
    """At most the limit kept, at a stride from the motion's start, across chunks."""
    trajectory = short_mold[1].trajectory
    thinned = Thinned(limit=1000)
    for first in range(0, len(trajectory), 777):
        thinned.add(trajectory.part(first, min(first + 777, len(trajectory))))
    kept = thinned.trajectory()
    assert len(kept) <= 1000
    np.testing.assert_array_equal(kept.t, trajectory.t[::thinned.stride])


@pytest.mark.parametrize('processes', [1, 2])
def test_tlp_plan_plans_a_long_path_window_by_window(capsys, tmp_path, monkeypatch, processes):
    """
    The mould case through the command: windows, the first output, the peak memory.

    Twelve lines (about 3 200 grid points) in windows of 800 against one window: the same
    samples' count within the motion-time difference, within 0.5 % of the motion time; on
    one process and on two (the second half in a worker, joined to the first).
    """
    monkeypatch.setattr(parallel, 'PARALLEL_MIN_POINTS', 1000)
    request = tmp_path / 'mold.yaml'
    request.write_text('case: mold\n')
    long_mold = mold_case(lines=12, line_length=120.0)
    one = plan(long_mold)
    assert one.feasible, one.message
    original = request_module._case

    def small_case(name, options):
        return long_mold if name == 'mold' else original(name, options)

    monkeypatch.setattr(request_module, '_case', small_case)
    code = main([str(request), '--window-points', '800', '--processes', str(processes),
                 '--json', str(tmp_path / 'summary.json'),
                 '--trajectory', str(tmp_path / 'out.npz')])
    assert code == EXIT_OK, capsys.readouterr()
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['feasible'] and summary['windows'] >= 4
    assert summary['processes'] == processes
    assert summary['motion_time'] == pytest.approx(one.motion_time, rel=5e-3)
    assert 0.0 < summary['first_output_time'] < summary['planning_time']
    assert summary['peak_memory'] > 0.0
    for kind in ('velocity', 'acceleration', 'jerk'):
        value = summary['utilisation'][kind]
        assert value is None or value <= 1.0 + 2e-3, (kind, value)
    with np.load(tmp_path / 'out.npz') as archive:
        t = archive['t']
        assert t.size == summary['samples'] and t[-1] == pytest.approx(summary['motion_time'])
        np.testing.assert_allclose(np.diff(t)[:-1], 1e-3, rtol=1e-6)  # one global 1 kHz grid
        assert np.all(np.abs(np.diff(archive['q'], axis=0)).max(axis=0) < 0.1)  # no jump


def test_a_request_sizes_a_long_pass(tmp_path):
    """case: {name: mold, lines: N} (blade: turns, seam: poses); other keys are refused."""
    problem, _ = request_module.problem_from_mapping(
        {'case': {'name': 'mold', 'lines': 3}}, tmp_path)
    assert problem.path.lines == 3
    problem, _ = request_module.problem_from_mapping(
        {'case': {'name': 'blade', 'turns': 0.5}}, tmp_path)
    assert problem.path.domain[1] > 0.0
    with pytest.raises(ValueError, match='mold takes'):
        request_module.problem_from_mapping({'case': {'name': 'mold', 'turns': 3}}, tmp_path)
    with pytest.raises(ValueError, match='case.lines'):
        request_module.problem_from_mapping({'case': {'name': 'mold', 'lines': 0}}, tmp_path)
    with pytest.raises(ValueError, match='case.name'):
        request_module.problem_from_mapping({'case': {'name': 'franka', 'lines': 3}}, tmp_path)
