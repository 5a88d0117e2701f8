"""The report as a small static site: ``index.html`` (the summary of every headline number
against its goal and published figure), one page per model family (``pages/<family>.html``,
registered in ``pipeline/viz/pages``), what changed since the baseline, and the recordings.

``build.build_site`` turns family pages, metrics, targets, the gate's comparison and the
recordings index into files; the report stage (``stages/report.py``) only gathers its inputs.
"""
