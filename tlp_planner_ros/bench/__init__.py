"""
Benchmarks of the planner against the paper's baselines and public peers (issue 5).

Run ``python -m tlp_planner_ros.bench`` or ``tlp_bench``. The peers (copp-py, toppra, CasADi
with IPOPT) are imported only when their method runs, and a missing one is reported as
skipped; nothing here is imported by the node.
"""
