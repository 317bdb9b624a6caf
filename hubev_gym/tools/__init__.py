"""The tools: what the console commands (:mod:`hubev_gym.cli`, one thin argparse main each)
run on top of the library.

- :mod:`~hubev_gym.tools.evaluation`: ``hubev-eval``, the one code path of every evaluation;
- :mod:`~hubev_gym.tools.leaderboard`: ``hubev-leaderboard``, with its statistics
  (:mod:`~hubev_gym.tools.board_stats`), where its runs go (:mod:`~hubev_gym.tools.backends`) and
  the evaluation suites (:mod:`~hubev_gym.tools.suites`);
- :mod:`~hubev_gym.tools.report`, :mod:`~hubev_gym.tools.paper`, :mod:`~hubev_gym.tools.figures`:
  ``hubev-report``, ``hubev-paper`` and the paper-style figures;
- :mod:`~hubev_gym.tools.sim`, :mod:`~hubev_gym.tools.bench`, :mod:`~hubev_gym.tools.bench_scaling`:
  ``hubev-sim``, ``hubev-bench``;
- :mod:`~hubev_gym.tools.outputs`: how every command writes its files (atomically, as one set);
- :mod:`~hubev_gym.tools.fuzz`: ``hubev-fuzz``, the permanent fault campaign.

The tools import the library (config, plant, control, maneuvers, envs, the policy registry);
``import hubev_gym`` and ``gym.make`` import no tool. Nothing is imported here: import a module by
its name.
"""
