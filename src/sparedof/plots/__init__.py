"""matplotlib figures of sparedof runs, written as PNG files.

- ``plots.paper``: the paper's Figs. 2 and 3 and what the detector saw, from two runs;
- ``plots.image_plane``: what the robot sees: both cameras' image planes with the
  features, their targets and their trails over a run;
- ``plots.evidence``: what a certified detector's evidence said over a run (its
  ``evidence_series`` is also what the run summary's ``redundancy.status`` reads).

matplotlib is imported inside the functions (Agg canvas, no display), so
importing this package costs nothing.
"""
