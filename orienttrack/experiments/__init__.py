"""Experiments on the synthetic world: the demo, the paper's evaluation, tracking on videos.

* :mod:`.demo` -- ``orienttrack demo``: render, estimate, track and plot two objects.
* :mod:`.reproduce` -- ``orienttrack reproduce``: the paper's tables on orienttrack's data.
  Its profiles (:mod:`.reproduce_profiles`), group scores (:mod:`.reproduce_scores`), verdicts
  on the paper's claims (:mod:`.reproduce_claims`) and report (:mod:`.reproduce_report`).
* :mod:`.tracking` -- ``orienttrack track``: the filters over rendered videos.
* :mod:`.pipeline` -- base estimator, estimator inputs, fitting and evaluation.
* :mod:`.components` -- the paper's methods and the filters, looked up with clear errors.
* :mod:`.report` -- markdown tables and the JSON of results.

Importing this package imports nothing heavy; torch is imported by the runs.
"""
