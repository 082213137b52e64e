"""The paper layer: what a paper claims, measured on the benchmark (``barc-bench reproduce``).

A paper is a data file here (``barc.toml``: the BaRC paper's experiments and claims), loaded by
:mod:`~barc_bench.paper.spec`. :mod:`~barc_bench.paper.claims` measures its claims with the rule kinds of
:mod:`~barc_bench.paper.rules` on the evidence a leaderboard folder holds (:mod:`~barc_bench.paper.evidence`);
:mod:`~barc_bench.paper.report` writes the claims table, :mod:`~barc_bench.paper.figures` the experiments'
figures, and :mod:`~barc_bench.paper.reproduce` is the command. The layer sits on top: it uses
``barc_bench.benchmark`` (publishing, records, statistics) and ``barc_bench.viz``, and nothing below imports it.
"""
