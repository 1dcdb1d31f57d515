"""The report's sections, one module per study or table.

Each module defines ``REPORT_SECTION = {"id", "title", "order"}`` and
``report_section(ctx) -> Section`` (and optionally ``report_tasks`` and
``run_report_task`` for work the report spreads over processes), plus the
``main()`` of its thin entry point in the repository's ``analysis/``.
"""
