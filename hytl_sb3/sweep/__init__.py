"""Grids of ``hytl-train`` runs: the grid file, one trial's run, the sweep summary.

``hytl_sb3.cli.sweep`` (the ``hytl-sweep`` command) runs the trials as Ray tasks; this package
holds what does not need Ray: :mod:`~hytl_sb3.sweep.grid` reads and expands the grid file,
:mod:`~hytl_sb3.sweep.trial` brings one run folder to its budget (the body of a Ray task), and
:mod:`~hytl_sb3.sweep.summary` tabulates the finished runs.
"""
