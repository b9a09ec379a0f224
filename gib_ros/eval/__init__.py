"""Evaluation of the core: the reference solver, metrics, analytic equilibria, automatic
resolution and the stability classification. Depends on :mod:`gib_ros.core`; the core never
imports from here."""
