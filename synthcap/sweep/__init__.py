"""Robustness and ablation sweeps: ``synthcap sweep SPEC.toml --out DIR``.

A spec (:mod:`~synthcap.sweep.spec`) names a base (a test-set generate config and a checkpoint
chain or a training recipe), one or two axes (:mod:`~synthcap.sweep.axes`) and seeds; the plan
(:mod:`~synthcap.sweep.cells`) turns it into cells and the data jobs their takes come from; the
jobs (:mod:`~synthcap.sweep.jobs`: generate, retrain through the checkpoint provenance
(:mod:`~synthcap.sweep.stages`), predict, evaluate) run on Ray or in processes
(:mod:`~synthcap.job_engine`); the outputs are a CSV of every cell
(:mod:`~synthcap.sweep.results`), tables in the paper's Table 7/8/9 layout
(:mod:`~synthcap.sweep.tables`) and plots (:mod:`~synthcap.sweep.plots`). :mod:`~synthcap.sweep.run`
ties them together.
"""
