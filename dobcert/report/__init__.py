"""The report layer: every table the CLI prints and the answers in words, from result objects.

:mod:`~dobcert.report.tables` (bisect, τ̄_v), :mod:`~dobcert.report.batch_tables` (map,
sweep), :mod:`~dobcert.report.reference_tables` (Theorem 2, Lemma 1) and
:mod:`~dobcert.report.answers` (what a run found, what to try next). They only format what
a result holds, never recompute an answer; the CLI prints what they return.
"""
