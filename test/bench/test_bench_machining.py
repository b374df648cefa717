"""The machining benchmark: one tlp_plan process per run, its figures, the Markdown."""

from tlp_planner_ros.bench import machining


def test_a_run_reports_the_figures_of_its_process(tmp_path):
    """A short mould pass through tlp_plan: windows, wall time, first output, memory, file."""
    case = {'name': 'mold', 'lines': 8}
    rows = []
    for method in machining.METHODS:
        row = machining.run_plan(case, method, str(tmp_path), window_points=1000,
                                 keep_trajectory=False)
        assert row['feasible'], row['message']
        assert row['windows'] >= 2 and row['trajectory_bytes'] > 0
        assert 0.0 < row['first_output_time'] < row['planning_time'] < row['wall_time']
        assert row['peak_memory'] > 0.0
        assert row['processes'] == 1  # 8 lines: below PARALLEL_MIN_POINTS
        assert not (tmp_path / f'mold_{method}_1000_None.npz').exists()
        assert (tmp_path / f'mold_{method}_1000_None.json').exists()
        row['pass'] = 'mold'
        rows.append(row)
    single = [{'pass': 'mold', 'grid_points': rows[0]['grid_points'], 'windows': 3,
               'windowed': 10.0, 'one_window': 10.0, 'difference': 0.0,
               'utilisation_difference': 0.0}]
    report = {'date': 'today', 'machine': 'here', 'rows': rows, 'one_window': single,
              'savings': {'mold': {'tlp': rows[0]['motion_time'],
                                   'lp': rows[1]['motion_time'], 'saved': 0.0}},
              'processes': {'mold': {'one': 20.0, 'two': 12.5, 'difference': 1e-5}}}
    text = machining.markdown(report)
    assert text.count('| mold | tlp |') == 1 and text.count('| mold | lp |') == 1
    assert '32.8%' in text  # the paper's figure next to ours
    assert '| mold | 20.0 | 12.5 | 1.60 | +1.0e-05 |' in text
