"""What homerisk is measured against: for each headline, what a competent user would write
instead (``scoring_numpy``, ``numba_loop``, ``profile_pandas`` + ``priors_pandas``,
``priors_polars``), and the plain pure-Python paper (``scoring``, ``algorithm1``, ``heatmap``),
checked beside. Each module's docstring says why it is fair; the suites and
``tests/test_bench_references.py`` check that every side gives the same results within a stated
tolerance, so that every ratio compares like with like.
"""
