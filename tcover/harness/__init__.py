"""The experiment harness: suites, benches and the reports made from them.

Suite specs, ``tcover bench`` runs and their results, known optima, gaps, audits and the
reports.  It is the report stage of the flow model -> solvers -> solution -> verify -> report
-> CLI: it drives solves and verification over many instances and reports on them, for the
CLI; nothing below it imports it.
"""
