"""The paper's study as one command (``ros2 run quad_psmc study``): the campaigns it needs, the
claims decided on their runs, and the report (REPORT.md, verdicts.json, figures)."""
