"""The benchmark harness: every headline figure is a ratio of two implementations timed
side by side in one run (interleaved A B A B …, medians of several repetitions).

``python -m bench [--quick] [--json]``; ``python -m bench.readme`` renders the README table.
"""
