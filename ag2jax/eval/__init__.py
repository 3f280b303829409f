"""Evaluation: the paper's tables and the benchmark harness (submodules are imported on use).

policy    evaluation episodes of a trained policy and their frames (``evaluate``)
paper     the paper's Table I / II numbers printed beside ours
progress  Table II: Spearman task-progress consistency of visual encoders on expert frames
tables    Table I (success per task / suite / overall, collecting runs) and the retargeting
          table
table1_rows  Table I's rows (train-config overrides, encoder source, measure), defined once
cells     Table I's per-cell store (one JSON per measured cell, config hash, refusals)
table1    the loop that trains a table's missing cells into the store (budget, resume)
table1_report  Table I from the stored cells: markdown, CSV, bar plots, curves
trace     GPU kernel time by kind and device idle gaps of a JAX profiler trace
bench     the harness of ``benchmarks/``: median timer, shared CLI options, CSV + JSON +
          markdown writer, visual-reward workload set-up
suite     named stages under a time budget, for ``benchmarks/run_all.py``
"""
