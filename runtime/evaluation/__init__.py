"""The evaluation harness: campaigns of generated tests over levels a-d and the oracle, their results and reports.

``generate.py`` writes RoboTest-form specs; ``campaign.py`` runs a campaign on a Dask cluster (``arcus harness run``,
resumable, each run a whole mission through the composition root), from the pairs ``campaign_plan.py`` plans, with
the measures of ``campaign_measures.py`` and the progress of ``campaign_progress.py``; ``level_list.py`` parses
``--levels``; ``results.py`` is a result row, ``verdicts.py`` the verdicts as Lincoln Lab gave them, ``report.py``
the HTML report (``report_figures.py`` its figures, ``report_cli.py`` its arguments); ``commands.py`` registers
``arcus harness``; ``fuzzing.py`` is what a broken or hostile peer might send (the robustness tests and benchmark).

May import: anything of Arcus; nothing imports it but the ``arcus`` command, tests and benchmarks. The per-run
perturbation driver a run uses is not here but in :mod:`arcus.runtime.harness`.
"""
