"""Identification (paper section 4.1, Fig. 4): excitation, FRF, parametric fits, model files.

* `excitation` — PRBS, low-crest multisines, chirps: one period each, at the loop period.
* `design` — a preset's `excitation` section -> the signal and its schedule in cycles.
* `player` — the one part the loop process imports: adds the precomputed signal per cycle.
* `frf` — joint input-output FRF over periods, uncertainty, coherence, confidence circles.
* `models` / `fit` — sampled responses of model (7) and the two-mass model; the fits.
* `analysis` / `report` — after a run: FRF, fits, model file, figure, summary, recording.
* `figure` — a PNG like the paper's Fig. 4 (the only importer of matplotlib).

`python -m runtime.ident RUN.rrd` identifies again from a saved recording.
"""
